"""Output files that are checked before the bake and replaced all at once
after it (pure Python; no bpy).

A bake can take minutes: an output path that cannot be written must fail
before it starts, not after.  And a bake that fails halfway (or a disk that
fills up) must leave the previous images and report as they were: every file
is first written under a temporary name next to its target, and only when all
of them are complete are they renamed over the targets (a rename within one
folder is atomic on POSIX file systems).
"""
import os
import tempfile


class OutputError(OSError):
    """An output path that cannot be used; the message names the option and path."""


def _probe(folder, what, path):
    """Proves the folder writable by creating and removing a file in it."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".pvacc-probe-", dir=folder)
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        raise OutputError("%s %s: cannot write in %s (%s)" % (what, path, folder, e.strerror or e)) from None


def prepare_folder(path, what="--images"):
    """Creates the folder (and its parents) if needed and checks it is writable."""
    folder = os.path.abspath(path)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError("%s %s: is a file, not a folder" % (what, path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise OutputError("%s %s: cannot create the folder (%s)" % (what, path, e.strerror or e)) from None
    _probe(folder, what, path)
    return folder


def prepare_file(path, what="--json"):
    """Creates the file's folder if needed and checks a file can be written there."""
    target = os.path.abspath(path)
    if os.path.isdir(target):
        raise OutputError("%s %s: is a folder, not a file" % (what, path))
    folder = os.path.dirname(target)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError("%s %s: %s is a file, not a folder" % (what, path, folder))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise OutputError("%s %s: cannot create the folder %s (%s)"
                          % (what, path, folder, e.strerror or e)) from None
    _probe(folder, what, path)
    return target


class StagedFiles:
    """Files written under temporary names, renamed over their targets by
    commit() or removed by discard() (also on leaving a with-block with an
    exception)."""

    def __init__(self):
        self._staged = []   # (temporary, target)

    def path_for(self, target):
        """A temporary path in the target's folder to write the target's content to."""
        target = os.path.abspath(target)
        fd, tmp = tempfile.mkstemp(prefix=".pvacc-", suffix=os.path.splitext(target)[1],
                                   dir=os.path.dirname(target))
        os.close(fd)
        self._staged.append((tmp, target))
        return tmp

    def targets(self):
        return [t for _, t in self._staged]

    def commit(self):
        umask = os.umask(0)
        os.umask(umask)
        for tmp, target in self._staged:
            os.chmod(tmp, 0o666 & ~umask)   # mkstemp's files are private; outputs are not
            os.replace(tmp, target)
        self._staged = []

    def discard(self):
        for tmp, _ in self._staged:
            try:
                os.remove(tmp)
            except OSError:
                pass
        self._staged = []

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is not None:
            self.discard()
        return False
