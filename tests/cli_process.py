"""``bsr-gym ARGS`` (or ``python SCRIPT ARGS``) in a process of its own, without paying for Python's imports each time.

The tests run the command line some two hundred times, most of them to see a bad input refused in
one line; a fresh ``python -m bsr_gym.cli`` spends half a second importing before it says so. Here
one server per test process imports the command line and the libraries it uses once, and forks a
child per command. The child is a process like the one a user starts: its own stdin (empty),
stdout and stderr file descriptors, working directory, environment, warnings printed as Python
prints them, atexit handlers, exit status. It differs only in what was imported before it ran, so
the server refuses to start if those imports print or warn anything (a fresh process would show it).

A command a test signals mid-run (SIGSTOP, SIGKILL, its whole process group) is started with :func:`start`:
a handle with the pid, ``poll``, ``send_signal`` and ``communicate``, as ``subprocess.Popen``'s.
A ``PYTHONPATH`` that puts folders before this process's path is given to the child (its
``sys.path`` and environment), unless a folder holds a module imported already.
Commands that must start from nothing (a package hidden first, another ``PYTHONPATH``) keep using
``subprocess`` directly. One difference is known: a library that ends the process with C's
``exit()`` from a thread of its own (PyBullet's window, asked for without a display) deadlocks in
a child with torch loaded (torch's destructors wait for the GIL), where a fresh process exits at
once; a test that expects a refusal there then fails by its timeout instead.
"""
from __future__ import annotations

import atexit
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

# What the commands import on their way to work or to a refusal (pycma: 1.4 s of scipy.stats, for every script that
# searches by CMA-ES); torch and SB3 (the rl extra) when installed.
PRELOAD = ["numpy", "scipy.spatial.transform", "gymnasium", "bsr_gym", "bsr_gym.cli", "bsr_gym.envs.mr_jello",
           "bsr_gym.envs.articulated", "bsr_gym.optimizers", "bsr_gym.metrics", "bsr_gym.render", "imageio.v3",
           "cma", "torch", "stable_baselines3"]

SERVER = r'''
import atexit, contextlib, importlib, io, json, os, runpy, signal, sys, tempfile, traceback, warnings

said, caught = io.StringIO(), []
with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
    warnings.simplefilter("default")  # what a fresh process shows
    for name in json.loads(sys.argv[1]):
        try:
            importlib.import_module(name)
        except ImportError:  # an extra not installed: the command finds it missing as a user's would
            pass
noise = said.getvalue() + "".join(f"{w.category.__name__}: {w.message}\n" for w in caught
                                  if not issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning)))
reply = sys.stdout
print(json.dumps({"ready": not noise, "noise": noise}), file=reply, flush=True)
child = None
for line in sys.stdin:
    request = json.loads(line)
    pid = os.fork()
    if pid == 0:
        child = request
        break
    print(json.dumps({"pid": pid}), file=reply, flush=True)
    _, status = os.waitpid(pid, 0)
    print(json.dumps({"returncode": os.waitstatus_to_exitcode(status)}), file=reply, flush=True)
if child is None:
    sys.exit(0)
# the child: a command line process of its own
if child["session"]:
    os.setsid()  # a process group of its own, as subprocess's start_new_session
sys.stdin.close()
for fd, path, mode in ((0, os.devnull, os.O_RDONLY), (1, child["stdout"], os.O_WRONLY), (2, child["stderr"], os.O_WRONLY)):
    os.dup2(os.open(path, mode), fd)
sys.stdin = open(0, closefd=False)
os.chdir(child["cwd"])
os.environ.clear()
os.environ.update(child["env"])
tempfile.tempdir = None  # found again from this environment's TMPDIR, as a fresh process finds it
sys.path[1:1] = child["path"]  # PYTHONPATH's entries put before ours, where a fresh interpreter puts them
signal.signal(signal.SIGINT, signal.default_int_handler)
try:
    if child["script"] is None:
        sys.argv = ["bsr-gym", *child["args"]]
        from bsr_gym.cli import main
        code = main(child["args"])
    else:  # as `python SCRIPT ARGS` runs it: its folder first on the path, run as __main__
        sys.argv = [child["script"], *child["args"]]
        sys.path[0] = os.path.dirname(os.path.abspath(child["script"]))
        runpy.run_path(child["script"], run_name="__main__")
        code = 0
except SystemExit as done:
    code = done.code
except BaseException:
    traceback.print_exc()
    code = 1
if code is not None and not isinstance(code, int):
    print(code, file=sys.stderr)
    code = 1
# as an interpreter ends: the atexit handlers and the streams flushed (tearing down the modules, which
# nothing of a command's outcome depends on, is skipped: with torch imported it takes most of a second)
atexit._run_exitfuncs()
sys.stdout.flush()
sys.stderr.flush()
os._exit(code or 0)
'''


class CliServer:
    """One forking server for this test process (pytest-xdist worker), started on first use."""

    def __init__(self) -> None:
        self.process: subprocess.Popen | None = None
        self.running: Started | None = None
        self._pending = b""

    def _start(self) -> None:
        self._pending = b""
        self.process = subprocess.Popen([sys.executable, "-c", SERVER, json.dumps(PRELOAD)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, bufsize=0)
        hello = self._reply(timeout=300)
        if not hello["ready"]:
            self.process.kill()
            raise RuntimeError(f"the imports before a command printed or warned, which a fresh process would "
                               f"show:\n{hello['noise']}")

    def _reply(self, timeout: float) -> dict | None:
        """The server's next line as JSON, or None if none came within ``timeout`` seconds."""
        fd = self.process.stdout.fileno()
        while b"\n" not in self._pending:
            ready, _, _ = select.select([fd], [], [], timeout)
            if not ready:
                return None
            chunk = os.read(fd, 65536)
            if not chunk:
                raise RuntimeError("the command-line server ended unexpectedly")
            self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return json.loads(line)

    def start(self, args, cwd=None, env: dict | None = None, script: str | None = None,
              new_session: bool = False) -> Started:
        """``bsr-gym *args`` (``python script *args`` with ``script``) started, not waited for: one at
        a time (the server waits for it before it forks the next)."""
        if self.running is not None and self.running.returncode is None:
            raise RuntimeError("a started command is still running: communicate() with it first")
        if self.process is None or self.process.poll() is not None:
            self._start()
        args = [str(a) for a in args]
        env = dict(os.environ if env is None else env)
        extra = _prepended(env.get("PYTHONPATH"), os.environ.get("PYTHONPATH"))
        folder = tempfile.TemporaryDirectory()
        out, err = Path(folder.name, "stdout"), Path(folder.name, "stderr")
        out.touch(), err.touch()
        request = {"args": args, "cwd": str(cwd or os.getcwd()), "env": env, "script": script,
                   "stdout": str(out), "stderr": str(err), "session": new_session, "path": extra}
        self.process.stdin.write((json.dumps(request) + "\n").encode())
        command = ["bsr-gym", *args] if script is None else ["python", script, *args]
        self.running = Started(self, self._reply(timeout=60)["pid"], folder, command)
        return self.running

    def run(self, args, cwd=None, timeout: float = 600, env: dict | None = None,
            script: str | None = None) -> subprocess.CompletedProcess:
        """``bsr-gym *args`` (``python script *args`` with ``script``) as ``subprocess.run(...,
        capture_output=True, text=True)`` would give it."""
        started = self.start(args, cwd=cwd, env=env, script=script)
        stdout, stderr = started.communicate(timeout)
        return subprocess.CompletedProcess(started.args, started.returncode, stdout, stderr)

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.stdin.close()
            self.process.wait(timeout=30)


def _prepended(theirs: str | None, ours: str | None) -> list[str]:
    """The entries a command's PYTHONPATH puts before this process's own (none if it is the same).
    Refused, as a command to run with subprocess, if it is another path or if an entry holds a
    module of a name already imported: the forked command would run the one imported before."""
    if theirs == ours:
        return []
    entries = (theirs or "").split(os.pathsep)
    kept = (ours or "").split(os.pathsep) if ours else []
    if not theirs or (kept and entries[-len(kept):] != kept):
        raise ValueError("a command with another PYTHONPATH imports other modules: run it with subprocess")
    added = entries[:len(entries) - len(kept)]
    for entry in added:
        shadowing = sorted(name for name in (os.listdir(entry) if os.path.isdir(entry) else ())
                           if name.split(".")[0] in sys.modules)
        if shadowing:
            raise ValueError(f"PYTHONPATH's {entry} holds {', '.join(shadowing)}, imported already: run it with subprocess")
    return added


class Started:
    """A command the server forked and has not yet reported on: as much of ``subprocess.Popen``
    as a test that signals it mid-run uses (its output is read once it has ended)."""

    def __init__(self, server: CliServer, pid: int, folder: tempfile.TemporaryDirectory, args: list[str]) -> None:
        self.server, self.pid, self.args, self._folder = server, pid, args, folder
        self.returncode: int | None = None

    def _ended(self, timeout: float) -> bool:
        if self.returncode is None:
            done = self.server._reply(timeout)
            if done is None:
                return False
            self.returncode = done["returncode"]
        return True

    def poll(self) -> int | None:
        self._ended(0)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def wait(self, timeout: float | None = None) -> int:
        if not self._ended(1e9 if timeout is None else timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def communicate(self, timeout: float | None = None) -> tuple[str, str]:
        """(stdout, stderr) once it has ended; killed if it has not within ``timeout`` seconds."""
        out, err = (Path(self._folder.name, name) for name in ("stdout", "stderr"))
        if not self._ended(1e9 if timeout is None else timeout):
            self.kill()
            self._ended(60)
            raise subprocess.TimeoutExpired(self.args, timeout, out.read_text(), err.read_text())
        said = out.read_text(), err.read_text()
        self._folder.cleanup()
        return said


_SERVER = CliServer()
atexit.register(_SERVER.close)


def bsr_gym(*args, cwd=None, timeout: float = 600, env: dict | None = None, check: bool = False
            ) -> subprocess.CompletedProcess:
    """``bsr-gym ARGS`` in a fresh process (forked from one that has done the imports): its exit
    status, stdout and stderr. ``check``: raise CalledProcessError on a nonzero status."""
    done = _SERVER.run(args, cwd=cwd, timeout=timeout, env=env)
    if check:
        done.check_returncode()
    return done


def start(*args, script=None, cwd=None, env: dict | None = None, new_session: bool = False) -> Started:
    """``bsr-gym ARGS`` (``python SCRIPT ARGS`` with ``script``) forked and left running, for a test
    that signals it (``new_session``: in a process group of its own, for ``os.killpg``)."""
    return _SERVER.start(args, cwd=cwd, env=env, script=None if script is None else str(script), new_session=new_session)


def python(script, *args, cwd=None, timeout: float = 600, env: dict | None = None) -> subprocess.CompletedProcess:
    """``python SCRIPT ARGS`` in a fresh process (forked from one that has done the imports): its
    exit status, stdout and stderr."""
    return _SERVER.run(args, cwd=cwd, timeout=timeout, env=env, script=str(script))
