"""The layers of the code, read from the source, and their picture (docs/architecture.md).

``python docs/architecture.py`` parses every module of the five packages with the ast module,
puts each in its layer by its path, counts the imports between layers and draws
docs/architecture.png: one row per layer, one column per package, the modules in each cell, the
imports between layers on the right. tests/test_architecture.py checks the same rules
(:data:`MAY_IMPORT`, :data:`MAY_IMPORT_ROS`) against the same import graph.
"""

import ast
import collections
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Package -> the folder holding it; the order is the order of dependence (a package imports
# only itself and the packages before it).
PACKAGES = {
    'hsv_bag': ROOT / 'hsv_bag',
    'hsv_sim': ROOT / 'hsv_sim',
    'hsv_controller': ROOT / 'hsv_controller',
    'gm_tuner': ROOT / 'gm_tuner',
    'hsv_bringup': ROOT / 'ros2_ws' / 'src' / 'hsv_bringup',
}
ORDER = list(PACKAGES)
# What counts as a ROS module: rclpy, launch and every interface package. ament_index_python is
# not one: it reads the index files of an install tree (where a package's share is), no
# middleware.
ROS_MODULE = re.compile(r'^(rclpy|rosbag2_py|launch|launch_ros|\w+_(msgs|srvs))$')
# Bottom up.
LAYERS = ('contract', 'numerics', 'glue', 'application', 'cli')
DESCRIPTIONS = {
    'contract': 'topic names and types, run status,\nparameter and YAML files',
    'numerics': 'model, law, guardian maps,\nbag format: no ROS module',
    'glue': 'nodes and the ROS runtime\n(every `ros` subpackage)',
    'application': 'reports, figures, maneuvers,\nflight logs (hsv_bringup top)',
    'cli': 'the `hsv` command line\n(hsv_bringup.cli)',
}
# Layer -> the layers its modules may import: only down.
MAY_IMPORT = {layer: set(LAYERS[: LAYERS.index(layer) + 1]) for layer in LAYERS}
MAY_IMPORT_ROS = {'glue', 'cli'}


def layer_of(module: str) -> str | None:
    """The layer of a dotted module name of the project, None for a module outside it."""
    parts = module.split('.')
    if parts[0] not in PACKAGES:
        return None
    if parts[:2] == ['hsv_sim', 'contract']:
        return 'contract'
    if len(parts) > 1 and parts[1] == 'ros':
        return 'glue'
    if parts[0] == 'hsv_bringup':
        return 'cli' if parts[1:2] == ['cli'] else 'application'
    return 'numerics'


def modules() -> dict[str, pathlib.Path]:
    """{dotted name: path} of every module of the five packages."""
    found = {}
    for package, folder in PACKAGES.items():
        for path in sorted((folder / package).rglob('*.py')):
            parts = list(path.relative_to(folder).with_suffix('').parts)
            if parts[-1] == '__init__':
                parts.pop()
            found['.'.join(parts)] = path
    return found


def imports(module: str, source: str, is_package: bool = False) -> list[tuple[str, int]]:
    """[(imported dotted name, line)] of one module's source, imports inside functions included;
    ``from a import b`` gives ``a.b`` (b may be a module), relative imports are resolved."""
    package = module.split('.') if is_package else module.split('.')[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module.split('.') if node.module else []
            if node.level:
                base = package[: len(package) - node.level + 1] + base
            names = ['.'.join(base + [alias.name]) for alias in node.names]
        else:
            continue
        found += [(name, node.lineno) for name in names]
    return found


def violations(module: str, source: str, is_package: bool = False) -> list[str]:
    """The broken rules of one module, one line each."""
    layer = layer_of(module)
    package = module.split('.')[0]
    broken = []
    for name, line in imports(module, source, is_package):
        where = f'{module}:{line} imports {name}'
        top = name.split('.')[0]
        if ROS_MODULE.match(top):
            if layer not in MAY_IMPORT_ROS:
                broken.append(f'{where}: a ROS module in the {layer} layer')
            continue
        target = layer_of(name)
        if target is None:
            continue
        if ORDER.index(top) > ORDER.index(package):
            broken.append(f'{where}: {package} may not import the later package {top}')
        if target not in MAY_IMPORT[layer]:
            broken.append(f'{where}: the {layer} layer may not import the {target} layer')
    return broken


def layer_edges(
    found: dict[str, pathlib.Path],
) -> tuple[collections.Counter[tuple[str | None, str | None]], collections.Counter[str | None]]:
    """{(importing layer, imported layer): number of importing modules}, across layers, and
    {layer: number of its modules importing a ROS module}."""
    edges, ros = collections.Counter(), collections.Counter()
    for module, path in found.items():
        layer = layer_of(module)
        names = [name for name, _ in imports(module, path.read_text(), path.stem == '__init__')]
        targets = {layer_of(name) for name in names} - {None, layer}
        edges.update((layer, target) for target in targets)
        ros[layer] += any(ROS_MODULE.match(name.split('.')[0]) for name in names)
    return edges, ros


def draw(found: dict[str, pathlib.Path], out: pathlib.Path) -> None:
    """docs/architecture.png: layers as rows, packages as columns, module names in the cells."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    cells = collections.defaultdict(list)
    for module in found:
        parts = module.split('.')
        short = '.'.join(parts[1:]) or '__init__'
        if short.endswith('__init__') or short in ('ros', 'contract', 'cli', 'robust'):
            continue
        for prefix in ('ros.', 'contract.', 'cli.'):
            short = short.removeprefix(prefix)
        cells[layer_of(module), parts[0]].append(short)
    edges, ros = layer_edges(found)
    colours = {
        'contract': '#fde9c9',
        'numerics': '#d8ecd3',
        'glue': '#d4e4f4',
        'application': '#ece0f2',
        'cli': '#f2d9d9',
    }
    columns = ORDER
    figure, axes = plt.subplots(figsize=(18, 11))
    width, gap, label_width = 1.25, 0.04, 1.15
    heights = {
        layer: max(2.0, 0.5 + 0.2 * max(len(cells[layer, p]) for p in columns) / 2)
        for layer in LAYERS
    }
    bottom = 0.0
    centres = {}
    for layer in LAYERS:
        height = heights[layer]
        centres[layer] = bottom + height / 2
        axes.add_patch(
            plt.Rectangle((0, bottom), label_width - gap, height - gap, color=colours[layer])
        )
        axes.text(
            0.05, bottom + height - 0.15, layer, fontsize=13, weight='bold', va='top', ha='left'
        )
        axes.text(0.05, bottom + height - 0.5, DESCRIPTIONS[layer], fontsize=8.5, va='top')
        for column, package in enumerate(columns):
            x = label_width + column * width
            names = sorted(cells[layer, package])
            if not names:
                continue
            axes.add_patch(
                plt.Rectangle((x, bottom), width - gap, height - gap, color=colours[layer])
            )
            half = (len(names) + 1) // 2
            for part, chunk in enumerate((names[:half], names[half:])):
                axes.text(
                    x + 0.04 + part * width / 2,
                    bottom + height - 0.12,
                    '\n'.join(chunk),
                    fontsize=7.5,
                    va='top',
                    family='monospace',
                )
        bottom += height
    for column, package in enumerate(columns):
        axes.text(
            label_width + column * width + width / 2,
            bottom + 0.1,
            package,
            ha='center',
            fontsize=12,
            weight='bold',
        )
    right = label_width + len(columns) * width
    for index, (source, target) in enumerate(sorted(edges, key=lambda e: LAYERS.index(e[0]))):
        x = right + 0.15 + 0.16 * index
        axes.annotate(
            '',
            xy=(x, centres[target]),
            xytext=(x, centres[source]),
            arrowprops={
                'arrowstyle': '->',
                'color': '#555555',
                'lw': 0.6 + 0.08 * edges[source, target],
            },
        )
        axes.text(
            x + 0.02,
            (centres[source] + centres[target]) / 2,
            f'{source} -> {target}: {edges[source, target]}',
            fontsize=7,
            rotation=90,
            va='center',
        )
    axes.text(
        right + 0.15,
        bottom + 0.1,
        'imports between layers\n(number of importing modules)',
        fontsize=9,
        va='bottom',
    )
    ros_text = ', '.join(f'{layer} {ros[layer]}' for layer in LAYERS)
    axes.set_title(
        'Layers of the code: imports go down only; package columns import only the columns to '
        f'their left.\nModules importing a ROS module: {ros_text}',
        fontsize=11,
    )
    axes.set_xlim(0, right + 0.3 + 0.16 * len(edges))
    axes.set_ylim(0, bottom + 0.5)
    axes.axis('off')
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = pathlib.Path(argv[0]) if argv else ROOT / 'docs' / 'architecture.png'
    found = modules()
    broken = [
        each
        for module, path in found.items()
        for each in violations(module, path.read_text(), path.stem == '__init__')
    ]
    for each in broken:
        print(each, file=sys.stderr)
    draw(found, out)
    counts = collections.Counter(layer_of(module) for module in found)
    print(f'{out}: ' + ', '.join(f'{layer} {counts[layer]} modules' for layer in LAYERS))
    return 1 if broken else 0


if __name__ == '__main__':
    sys.exit(main())
