"""``hsv bag info BAG`` and ``hsv bag export BAG --csv DIR``: inspect and export a bag.

BAG is a rosbag2 directory or a bare ``.mcap`` file. ``info`` lists topics, types, counts,
the simulation-time span and whether every file ends cleanly (or was truncated, and how many
messages were recovered). ``export`` writes one CSV file per topic, SI units and radians.
"""

import argparse
import csv
import json
import pathlib
import sys
from collections.abc import Iterable
from typing import Any

from hsv_bag.errors import BagError
from hsv_bag.flatten import message_rows
from hsv_bag.reader import BagInfo, BagReader
from hsv_bag.ros.messages import decode
from hsv_sim.contract import run_status

from hsv_bringup import flight_log
from hsv_bringup.cli import CliError, paths

NS_PER_S = 1e9


def warn(text: str) -> None:
    """One warning line on stderr (the command goes on)."""
    print(f'hsv: warning: {text}', file=sys.stderr, flush=True)


def open_bag(path: str | pathlib.Path, warn_incomplete: bool = True) -> BagReader:
    """A BagReader of ``path``, or CliError with the reader's one-line reason. A damaged or
    truncated bag is read as far as it is readable, with one warning saying what is lost."""
    try:
        reader = BagReader(path)
    except BagError as exc:
        raise CliError(str(exc)) from None
    info = reader.info()
    if warn_incomplete and info.damaged:
        warn(
            f'{info.path}: damaged: {info.message_count} messages recovered, {info.lost} lost '
            '(hsv bag info BAG says where)'
        )
    elif warn_incomplete and info.truncated:
        warn(f'{info.path}: truncated: the {info.message_count} messages before the cut are used')
    return reader


def info_dict(info: BagInfo) -> dict[str, Any]:
    """The JSON form of a BagInfo (times in seconds of simulation time)."""
    return {
        'path': str(info.path),
        'messages': info.message_count,
        'start_s': info.start / NS_PER_S,
        'end_s': info.end / NS_PER_S,
        'duration_s': info.duration / NS_PER_S,
        'truncated': info.truncated,
        'damaged': info.damaged,
        'lost_messages': info.lost,
        'complete': not info.truncated and not info.damaged,
        'has_metadata': info.has_metadata,
        'files': [
            {
                'path': f.path.name,
                'bytes': f.size,
                'clean': f.clean,
                'messages': len(f.messages),
                'lost_messages': f.lost,
            }
            for f in info.files
        ],
        'topics': {name: dict(t) for name, t in info.topics.items()},
        'problems': list(info.problems),
    }


def print_info(info: BagInfo) -> None:
    ending = 'clean (every file has its summary and footer)'
    if info.truncated:
        ending = f'TRUNCATED: {info.message_count} messages recovered'
    if info.damaged:
        ending = f'DAMAGED: {info.message_count} messages recovered, {info.lost} lost'
    print(f'bag:         {info.path}')
    print(f'end:         {ending}')
    print(f'messages:    {info.message_count}')
    print(f'start:       {info.start / NS_PER_S:.6f} s (simulation time)')
    print(f'end time:    {info.end / NS_PER_S:.6f} s')
    print(f'duration:    {info.duration / NS_PER_S:.6f} s')
    for f in info.files:
        state = 'clean' if f.clean else 'truncated'
        if f.losses:
            state = f'{state}, damaged: {f.lost} messages lost'
        print(f'file:        {f.path.name}  {f.size} bytes  {len(f.messages)} messages  {state}')
    width = max((len(name) for name in info.topics), default=0)
    type_width = max((len(t['type']) for t in info.topics.values()), default=0)
    print('topics:')
    for name, topic in info.topics.items():
        print(f'  {name:<{width}}  {topic["type"]:<{type_width}}  {topic["count"]:>8}')
    for problem in info.problems:
        print(f'warning:     {problem}')


def run_summary(reader: BagReader) -> dict[str, Any] | None:
    """How the recorded run ended, from the plant's last run status: {state, sim_time_s,
    reason}, or None if the bag holds no plant status."""
    try:
        status = flight_log.run_statuses(reader).get('hsv_plant')
    except BagError as exc:
        raise CliError(str(exc)) from None
    if status is None:
        return None
    return {
        'state': status[run_status.STATE],
        'sim_time_s': status[run_status.SIM_TIME],
        'reason': status[run_status.REASON],
    }


def run_info(args: argparse.Namespace) -> int:
    reader = open_bag(args.bag, warn_incomplete=False)  # info lists every problem itself
    info = reader.info()
    run = run_summary(reader)
    if args.json:
        print(json.dumps({**info_dict(info), 'run': run}, indent=2))
        return 0
    print_info(info)
    if run is not None:
        why = f' ({run["reason"]})' if run['state'] == run_status.STOPPED else ''
        print(f'run:         {run["state"]} at t = {run["sim_time_s"]:.2f} s{why}')
    return 0


def csv_name(topic: str) -> str:
    """``/hsv/state`` -> ``hsv_state.csv``."""
    return topic.strip('/').replace('/', '_') + '.csv'


def export_csv(
    reader: BagReader, directory: pathlib.Path, topics: Iterable[str] | None = None
) -> dict[str, int]:
    """Write one CSV per topic into ``directory``; returns {topic: rows written}."""
    rows_by_topic: dict[str, list[dict]] = {}
    columns: dict[str, dict[str, None]] = {}
    try:
        for message in reader.messages(topics):
            rows = message_rows(message.type, decode(message.type, message.data))
            table = rows_by_topic.setdefault(message.topic, [])
            keys = columns.setdefault(message.topic, {'log_time': None})
            for row in rows:
                row = {'log_time': message.log_time / NS_PER_S, **row}
                keys.update(dict.fromkeys(row))
                table.append(row)
    except BagError as exc:
        raise CliError(str(exc)) from None
    try:
        directory.mkdir(parents=True, exist_ok=True)
        for topic, table in rows_by_topic.items():
            with open(directory / csv_name(topic), 'w', newline='', encoding='utf-8') as out:
                writer = csv.DictWriter(out, fieldnames=list(columns[topic]), restval='')
                writer.writeheader()
                writer.writerows(table)
    except OSError as exc:
        raise CliError(f'cannot write CSV files to {directory}: {exc.strerror}') from None
    return {topic: len(table) for topic, table in rows_by_topic.items()}


def run_export(args: argparse.Namespace) -> int:
    reader = open_bag(args.bag)
    if args.topics:
        missing = sorted(set(args.topics) - set(reader.info().topics))
        if missing:
            raise CliError(f'topics not in the bag: {", ".join(missing)}')
    written = export_csv(reader, pathlib.Path(args.csv), args.topics)
    for topic, count in written.items():
        print(f'{pathlib.Path(args.csv) / csv_name(topic)}: {count} rows ({topic})')
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser('bag', help='inspect and export recorded bags')
    commands = parser.add_subparsers(dest='bag_command', metavar='ACTION')
    commands.required = True
    info = commands.add_parser('info', help='topics, counts, time span, clean end or truncated')
    info.add_argument('bag', type=pathlib.Path, help='bag directory or .mcap file')
    info.add_argument('--json', action='store_true', help='print the summary as JSON')
    info.set_defaults(func=run_info)
    export = commands.add_parser('export', help='write one CSV file per topic')
    export.add_argument('bag', type=pathlib.Path, help='bag directory or .mcap file')
    export.add_argument(
        '--csv', required=True, metavar='DIR', type=paths.output_directory, help='output directory'
    )
    export.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    export.set_defaults(func=run_export)
