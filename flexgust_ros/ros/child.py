"""A ROS node in a child process, ``python -m <module> --ros-args ...``, with its output in a log file.

One helper for the demo driver (:mod:`flexgust_ros.ros.demo`), the controller battery
(:mod:`flexgust_ros.ros.battery`), the ROS tests and bench/bench_node.py: the arguments
(:func:`ros_args`) and environment (:func:`ros_env`) of a node, starting it, waiting for a line in
its log, signalling it and stopping it (SIGINT, then SIGKILL after a timeout) are done the same way
everywhere; so is calling a child's service from a test or benchmark (:func:`call_service`).
Imports neither rclpy nor rerun.

``own_group=True`` (the battery, which runs inside Dask worker processes) starts the child in a
process group of its own, signals the whole group, and makes the kernel kill the child when the
thread that started it dies (``PR_SET_PDEATHSIG``, set by a small exec wrapper rather than a
``preexec_fn``, which is unsafe in a threaded process; the signal survives ``execve``): a worker
killed with SIGKILL leaves no simulator or controller behind.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

#: [s] wait after SIGINT before SIGKILL
STOP_TIMEOUT_S = 20.0

#: ``python -c`` exec wrapper of ``own_group`` children: SIGKILL when the parent thread dies
#: (prctl PR_SET_PDEATHSIG = 1), nothing at all if the parent is already gone, then exec the command
_DIE_WITH_PARENT = ('import ctypes, os, signal, sys\n'
                    'ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)\n'
                    'if os.getppid() != int(sys.argv[1]):\n'
                    '    os._exit(70)\n'
                    'os.execvp(sys.argv[2], sys.argv[2:])\n')


def _ros_value(v):
    """A ``-p name:=value`` value (strings quoted for YAML, so that ``off`` stays a string)."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def ros_args(params_file, params):
    """``--params-file FILE -p name:=value ...`` for a child node: ``params`` maps dotted
    parameter names to values."""
    out = ['--params-file', str(params_file)]
    for k, v in params.items():
        out += ['-p', f'{k}:={_ros_value(v)}']
    return out


def ros_env(domain):
    """The environment of a child on DDS ``domain``: that domain only, discovery on this machine
    only, unbuffered output in one line per message."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; warns if set
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT', '[{severity}] [{name}]: {message}')
    return env


def call_service(node, srv_type, name, request, timeout, wait_s=20.0):
    """Call service ``name`` (type ``srv_type``) with ``request`` from this thread, with ``node``'s
    executor spinning in another; the response, or None if the service did not appear within
    ``min(timeout, wait_s)`` seconds or did not answer within ``timeout`` seconds.  (The test and
    benchmark client; the demo driver has its own, which also watches its children.)"""
    cli = node.create_client(srv_type, name)
    try:
        if not cli.wait_for_service(timeout_sec=min(timeout, wait_s)):
            return None
        fut = cli.call_async(request)
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        return fut.result() if fut.done() else None
    finally:
        node.destroy_client(cli)


class ChildNode:
    """``python -m module --ros-args *args`` with stdout and stderr copied line by line to a log file.

    Parameters
    ----------
    name : str
        Label; the log is ``log_dir/<name>.log`` (spaces become underscores).
    module : str
        Module run with ``python -m`` (e.g. ``flexgust_ros.ros.node``).
    args : sequence of str
        The ``--ros-args`` arguments (see :func:`ros_args`).
    env : dict
        Environment (see :func:`ros_env`).
    log_dir : path
        Folder of the log file.
    cwd : path, optional
        Working directory of the child (default: this process's).
    echo : callable(str), optional
        Also called with every output line, prefixed by ``[name]``.
    argv : sequence of str, optional
        A whole command line instead of ``python -m module --ros-args *args`` (``module`` and
        ``args`` are then ignored): a user's controller.
    own_group : bool
        A process group of its own (signals go to the whole group) and SIGKILL when the thread that
        started it dies (see the module docstring).
    """

    def __init__(self, name, module, args, env, log_dir, *, cwd=None, echo=None, argv=None, own_group=False):
        self.name = name
        self.log_path = Path(log_dir) / f'{name.replace(" ", "_")}.log'
        self._log = open(self.log_path, 'w', buffering=1)
        self._echo = echo
        self.own_group = bool(own_group)
        command = list(argv) if argv is not None else [sys.executable, '-m', module, '--ros-args', *args]
        #: what runs, for messages: the module, or the command line (shortened)
        self.what = module if argv is None else ' '.join(command)[:80]
        if self.own_group:
            command = [sys.executable, '-c', _DIE_WITH_PARENT, str(os.getpid()), *command]
        try:
            self.popen = subprocess.Popen(command, env=env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True, bufsize=1, errors='replace',
                                          start_new_session=self.own_group)
        except OSError:
            self._log.close()
            raise
        # a thread copies the pipe so that the child never blocks on a full pipe and the log is line-complete
        self._pump = threading.Thread(target=self._read, name=f'log {name}', daemon=True)
        self._pump.start()

    def _read(self):
        for line in self.popen.stdout:
            self._log.write(line)
            if self._echo is not None:
                self._echo(f'    [{self.name}] {line.rstrip()}')

    @property
    def pid(self):
        return self.popen.pid

    def returncode(self):
        """Exit status, or None while running."""
        return self.popen.poll()

    def send_signal(self, sig):
        """``sig`` to the child (to its whole process group with ``own_group``)."""
        if self.own_group:
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass
        else:
            self.popen.send_signal(sig)

    def log(self):
        """The output so far."""
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, n=30):
        """The last ``n`` lines of the output."""
        return '\n'.join(self.log().splitlines()[-n:])

    def wait_for_log(self, text, timeout):
        """True once ``text`` is in the output; False after ``timeout`` seconds or if the child exits
        without having written it."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.log():
                return True
            if self.popen.poll() is not None:
                self._pump.join(5)
                return text in self.log()
            time.sleep(0.1)
        return False

    def stop(self, sig=signal.SIGINT, timeout=STOP_TIMEOUT_S):
        """Send ``sig`` (if still running), wait (SIGKILL after ``timeout``); returns the exit status."""
        if self.popen.poll() is None:
            try:
                self.send_signal(sig)
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.send_signal(signal.SIGKILL) if self.own_group else self.popen.kill()
                self.popen.wait(10)
        if self.own_group:
            self.send_signal(signal.SIGKILL)  # whatever the child left in its group
        self._pump.join(5)
        if not self._log.closed:
            self._log.close()
        return self.popen.returncode
