"""The repository documents itself: no tracked file refers to a document outside it.

Every file name with a document suffix (.md, .txt, .rst, .pdf) that a tracked file mentions
must resolve inside the repository: relative to the mentioning file, relative to the
repository root, or (a bare name) as the name of a tracked file. The only exceptions are
files the project itself writes at run time and paths inside the container image.
"""

import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCUMENT = re.compile(r'(?<![\w/.-])((?:\.\.?/)?[\w./-]*[\w-]\.(?:md|txt|pdf|rst))\b')
# Files the project writes when it runs (hsv report, docker/pins.py), not documents it ships.
WRITTEN_AT_RUN_TIME = {'REPORT.md', 'pins.txt'}
# Inside the container image (docker/Dockerfile copies files there while it builds).
IMAGE_PREFIX = '/tmp/hsv/'
# Words that can only point outside the repository (the steering documents, the shared folder).
OUTSIDE = ('../shared', 'shared/paper', '/work/', 'SPEC.md', 'INTERFACES.md', 'EXAMPLES.md')
DOCS = (
    'model.md',
    'control_law.md',
    'tuning.md',
    'scheduling.md',
    'robustness.md',
    'scenarios.md',
    'running.md',
    'ros_interface.md',
    'bags.md',
    'foxglove.md',
    'containers.md',
    'reliability.md',
    'benchmarks.md',
    'paper_deviations.md',
    'extending.md',
    'architecture.md',
    'development.md',
    'cluster.md',
)
# Development history belongs in git, not in the user documentation: issue numbers, commit
# hashes (7 to 40 hex digits with a letter and a digit), before/now comparisons.
HISTORY = (
    re.compile(r'\bissues?\s+#?\d+', re.IGNORECASE),
    re.compile(r'(?<![\w.-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w.-])'),
    re.compile(r'\b(?:before|now)\s*/\s*(?:now|before)\b', re.IGNORECASE),
)
# The front page stays a front page.
FRONT_PAGE_LINES = 200


def tracked_files():
    listed = subprocess.run(
        ['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    paths = [ROOT / name for name in listed.split('\0') if name]
    return [path for path in paths if path.is_file() and not path.is_symlink()]


def text_of(path):
    try:
        return path.read_text()
    except UnicodeDecodeError:
        return None


def unresolved_references(path, text, tracked_names):
    """The document names in ``text`` (of file ``path``) that resolve nowhere in the repo."""
    missing = []
    for match in DOCUMENT.finditer(text):
        reference = match.group(1)
        name = pathlib.PurePosixPath(reference).name
        if name in WRITTEN_AT_RUN_TIME or reference.startswith(IMAGE_PREFIX):
            continue
        candidates = [path.parent / reference, ROOT / reference]
        if any(candidate.resolve().is_relative_to(ROOT) for candidate in candidates) and any(
            candidate.is_file() for candidate in candidates
        ):
            continue
        if '/' not in reference and reference in tracked_names:
            continue
        missing.append(reference)
    return missing


@pytest.fixture(scope='module')
def files():
    # This file names the outside documents on purpose, as what the checks look for.
    here = pathlib.Path(__file__).resolve()
    return [
        (path, text)
        for path in tracked_files()
        if path != here and (text := text_of(path)) is not None
    ]


def test_every_referenced_document_is_in_the_repository(files):
    tracked_names = {path.name for path, _ in files}
    problems = {
        str(path.relative_to(ROOT)): missing
        for path, text in files
        if (missing := unresolved_references(path, text, tracked_names))
    }
    assert problems == {}


def test_no_file_points_at_the_shared_folder_or_steering_documents(files):
    hits = [
        f'{path.relative_to(ROOT)}:{number}: {line.strip()}'
        for path, text in files
        for number, line in enumerate(text.splitlines(), start=1)
        if any(word in line for word in OUTSIDE)
    ]
    assert hits == []


def test_the_checker_sees_an_outside_reference():
    # The check itself can fail: a reference to a document that is not in the repository.
    tracked_names = {'README.md'}
    text = 'the equations are in SPEC.md section 3 and in docs/model.md'
    assert unresolved_references(ROOT / 'README.md', text, tracked_names) == ['SPEC.md']
    assert unresolved_references(ROOT / 'README.md', 'see ../shared/NOTES.md', set()) == [
        '../shared/NOTES.md'
    ]


@pytest.mark.parametrize('page', DOCS)
def test_docs_index_links_every_page(page):
    index = (ROOT / 'docs' / 'README.md').read_text()
    assert f'({page})' in index
    assert (ROOT / 'docs' / page).is_file()


def test_docs_index_lists_only_pages_that_exist():
    index = (ROOT / 'docs' / 'README.md').read_text()
    linked = set(re.findall(r'\]\(([\w-]+\.md)\)', index))
    pages = {path.name for path in (ROOT / 'docs').glob('*.md')} - {'README.md'}
    assert linked == pages
    assert set(DOCS) == pages


def user_documents():
    """README.md, the docs/ pages and the package READMEs: every tracked Markdown file."""
    return [path for path in tracked_files() if path.suffix == '.md']


def history_in(text):
    """The lines of ``text`` that quote development history, with what matched."""
    return [
        (number, match.group(0))
        for number, line in enumerate(text.splitlines(), start=1)
        for pattern in HISTORY
        for match in pattern.finditer(line)
    ]


def test_no_development_history_in_the_user_documentation():
    documents = user_documents()
    assert ROOT / 'README.md' in documents and ROOT / 'docs' / 'model.md' in documents
    hits = {
        str(path.relative_to(ROOT)): found
        for path in documents
        if (found := history_in(path.read_text()))
    }
    assert hits == {}


def test_the_history_check_sees_history():
    text = (
        'the fix of issue 17\n'
        'measured at commit `4db4e55`, then 25c0854^\n'
        '| offline run, s: now / before | 0.24 / 0.44 |\n'
        'the cost before/now\n'
        'a rate of 16777216 bytes, CD = 0.0043378, a hex-free d-deadline, ws://localhost:8765\n'
    )
    assert [number for number, _ in history_in(text)] == [1, 2, 2, 3, 4]


def test_the_front_page_is_short_and_names_the_two_commands():
    text = (ROOT / 'README.md').read_text()
    assert len(text.splitlines()) <= FRONT_PAGE_LINES
    assert 'make run' in text and 'make test' in text
    assert 'four packages' not in text and 'Five Python packages' in text
    makefile = (ROOT / 'Makefile').read_text()
    # Both commands create the venv when it is missing, as the README says.
    for target in ('run', 'test', 'check', 'check-fast'):
        rule = re.search(rf'^{target}:(.*)$', makefile, re.MULTILINE)
        assert rule is not None, target
    assert re.search(r'^run:.*\$\(STAMP\)', makefile, re.MULTILINE)
    assert re.search(r'^test: check test-container', makefile, re.MULTILINE)
    assert re.search(r'^(lint|check):.*(\$\(STAMP\)|lint)', makefile, re.MULTILINE)
