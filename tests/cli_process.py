"""``bsr-gym ARGS`` (or ``python SCRIPT ARGS``) in a process of its own, without paying for Python's imports each time.

The tests run the command line some two hundred times, most of them to see a bad input refused in
one line; a fresh ``python -m bsr_gym.cli`` spends half a second importing before it says so. Here
one server per test process imports the command line and the libraries it uses once, and forks a
child per command. The child is a process like the one a user starts: its own stdin (empty),
stdout and stderr file descriptors, working directory, environment, warnings printed as Python
prints them, atexit handlers, exit status. It differs only in what was imported before it ran, so
the server refuses to start if those imports print or warn anything (a fresh process would show it).

Commands that must start from nothing (a package hidden first, a signal sent mid-run) keep using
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
sys.stdin.close()
for fd, path, mode in ((0, os.devnull, os.O_RDONLY), (1, child["stdout"], os.O_WRONLY), (2, child["stderr"], os.O_WRONLY)):
    os.dup2(os.open(path, mode), fd)
sys.stdin = open(0, closefd=False)
os.chdir(child["cwd"])
os.environ.clear()
os.environ.update(child["env"])
tempfile.tempdir = None  # found again from this environment's TMPDIR, as a fresh process finds it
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

    def run(self, args, cwd=None, timeout: float = 600, env: dict | None = None,
            script: str | None = None) -> subprocess.CompletedProcess:
        """``bsr-gym *args`` (``python script *args`` with ``script``) as ``subprocess.run(...,
        capture_output=True, text=True)`` would give it."""
        if self.process is None or self.process.poll() is not None:
            self._start()
        args = [str(a) for a in args]
        env = dict(os.environ if env is None else env)
        if env.get("PYTHONPATH") != os.environ.get("PYTHONPATH"):
            raise ValueError("a command with another PYTHONPATH imports other modules: run it with subprocess")
        with tempfile.TemporaryDirectory() as folder:
            out, err = Path(folder, "stdout"), Path(folder, "stderr")
            out.touch(), err.touch()
            request = {"args": args, "cwd": str(cwd or os.getcwd()), "env": env, "script": script,
                       "stdout": str(out), "stderr": str(err)}
            self.process.stdin.write((json.dumps(request) + "\n").encode())
            pid = self._reply(timeout=60)["pid"]
            done = self._reply(timeout)
            command = ["bsr-gym", *args] if script is None else ["python", script, *args]
            if done is None:
                os.kill(pid, signal.SIGKILL)
                self._reply(timeout=60)
                raise subprocess.TimeoutExpired(command, timeout, out.read_text(), err.read_text())
            return subprocess.CompletedProcess(command, done["returncode"], out.read_text(), err.read_text())

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.stdin.close()
            self.process.wait(timeout=30)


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


def python(script, *args, cwd=None, timeout: float = 600, env: dict | None = None) -> subprocess.CompletedProcess:
    """``python SCRIPT ARGS`` in a fresh process (forked from one that has done the imports): its
    exit status, stdout and stderr."""
    return _SERVER.run(args, cwd=cwd, timeout=timeout, env=env, script=str(script))
