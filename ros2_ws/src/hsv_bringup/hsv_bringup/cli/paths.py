"""Output paths of the command line, checked before anything is deleted, written or run.

Each is an argparse ``type``: a path that cannot be written (its directory missing or read-only,
a file where a directory is wanted or the reverse) is refused while the arguments are read,
not after a run whose results it would then lose. The program deletes only what it wrote
itself: :func:`replaceable_bag` recognises a bag of its own recorder by its file names.
"""

import argparse
import os
import pathlib
import re


def _writable_directory(path):
    """The reason ``path`` (an existing directory, or one to create) cannot be written in, or
    None."""
    probe = path
    while not probe.exists():
        if probe.is_symlink():
            return f'{probe} is a broken symbolic link'
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        return f'{probe} is not a directory'
    if not os.access(probe, os.W_OK | os.X_OK):
        return f'directory {probe} is not writable'
    if probe != path:
        # Permissions do not tell everything (root may "write" to /proc, a full or read-only
        # mount): make the first missing directory, and remove it again.
        first = path
        while first.parent != probe:
            first = first.parent
        try:
            first.mkdir()
        except OSError as exc:
            return f'cannot create {first}: {exc.strerror}'
        first.rmdir()
    return None


def _creatable_file(path):
    """The reason the missing file ``path`` cannot be created, or None (it is created and
    removed again, in a directory checked by :func:`_writable_directory`)."""
    try:
        path.open('x').close()
    except OSError as exc:
        return exc.strerror
    path.unlink()
    return None


def output_file(text: str) -> str:
    """argparse type: a file to write; its directory must exist and be writable."""
    path = pathlib.Path(text)
    if not text or path.is_dir():
        raise argparse.ArgumentTypeError(f'{text!r} is a directory, not a file name')
    parent = path.parent
    if not parent.exists():
        raise argparse.ArgumentTypeError(f'cannot write {text}: directory {parent} does not exist')
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f'cannot write {text}: the file is not writable')
    reason = _writable_directory(parent) or (None if path.exists() else _creatable_file(path))
    if reason:
        raise argparse.ArgumentTypeError(f'cannot write {text}: {reason}')
    return text


def output_directory(text: str) -> str:
    """argparse type: a directory to write into (created, with its parents, when missing)."""
    path = pathlib.Path(text)
    if not text:
        raise argparse.ArgumentTypeError('the directory name is empty')
    reason = _writable_directory(path)
    if reason:
        raise argparse.ArgumentTypeError(f'cannot write into {text}: {reason}')
    return text


def new_bag_directory(text: str) -> str:
    """argparse type: a bag directory to record into: missing or empty, in a writable place."""
    path = pathlib.Path(text)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise argparse.ArgumentTypeError(f'{text} already exists and is not an empty directory')
    return output_directory(text)


def replaceable_bag(path: pathlib.Path) -> bool:
    """True if ``path`` is missing or a bag this program's recorder wrote (``metadata.yaml``
    and ``NAME_K.mcap`` files only): a directory that holds anything else is the user's."""
    path = pathlib.Path(path)
    if not path.exists():
        return True
    if not path.is_dir() or path.is_symlink():
        return False
    own = re.compile(re.escape(path.name) + r'_\d+\.mcap')
    return all(
        entry.is_file() and (entry.name == 'metadata.yaml' or own.fullmatch(entry.name))
        for entry in path.iterdir()
    )
