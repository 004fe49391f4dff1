"""Starting the installed executables as separate processes, as ``ros2 run`` would."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time
from typing import Any, Callable, IO, Mapping

from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError


def executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>`` from AMENT_PREFIX_PATH (what ``ros2 run`` runs)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'lib' / package / name
        if prefix and candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    here = Path(__file__).resolve()
    for parent in here.parents:  # running from a workspace without sourcing install/
        candidate = parent / 'install' / package / 'lib' / package / name
        if candidate.is_file():
            return candidate
    raise SwarmTeleopError(f'executable {package}/{name} not found: source install/setup.bash '
                           '(or run make setup) first')


DDS_PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def realtime_prefix(priority: int) -> tuple[str, ...]:
    """Command prefix that runs a process (and every thread it starts) under SCHED_FIFO at
    ``priority`` (1..99); none for 0."""
    return ('chrt', '--fifo', str(priority)) if priority else ()


def check_realtime_priority(priority: int) -> None:
    """Refuse early, with the reason, a priority that is out of range or not permitted."""
    if priority == 0:
        return
    if not 1 <= priority <= 99:
        raise SwarmTeleopError(f'--rt-priority: must be 0 (off) or in 1..99, got {priority}')
    if shutil.which('chrt') is None:
        raise SwarmTeleopError("--rt-priority needs util-linux's `chrt` command, which is not "
                               'installed')
    tried = subprocess.run([*realtime_prefix(priority), 'true'], capture_output=True,
                           text=True)
    if tried.returncode != 0:
        raise SwarmTeleopError(f'--rt-priority {priority}: SCHED_FIFO is not permitted here '
                               f'({tried.stderr.strip()}); run as root, raise the rtprio '
                               'limit (ulimit -r), or leave the option out')


def dds_profiles() -> str | None:
    """The Fast DDS profiles file installed with swarm_bringup
    (``share/swarm_bringup/config/dds/fastdds_profiles.xml``), None when not installed."""
    from ament_index_python.packages import get_package_share_directory, \
        PackageNotFoundError
    try:
        path = Path(get_package_share_directory('swarm_bringup'))
    except PackageNotFoundError:
        return None
    path = path / 'config' / 'dds' / 'fastdds_profiles.xml'
    return str(path) if path.is_file() else None


def ros_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of every ROS process we start: discovery stays on this host."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    env['PYTHONUNBUFFERED'] = '1'
    # a writer heartbeat of 250 ms instead of 3 s: a sample lost on the way is repaired in
    # time (config/dds/fastdds_profiles.xml); a profile of the user's own is kept
    profiles = dds_profiles()
    if profiles:
        env.setdefault(DDS_PROFILES_VARIABLE, profiles)
    env.setdefault('OPENBLAS_NUM_THREADS', '1')  # many small processes share two cores
    return env


PARAMS_FILE = 'params_file'
_PR_SET_PDEATHSIG = 1
try:  # looked up before any fork: the child only makes the call
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def _die_with_parent() -> None:
    """In a started child, before exec: SIGTERM when the process that started it ends, so
    nothing is left running even when the runner is killed (SIGKILL)."""
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


_TICK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


def process_usage(pid: int) -> dict[str, float] | None:
    """CPU seconds (user + system), resident and peak resident memory [MiB] of a running
    process, or None when it is gone (Linux /proc)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return None
    fields = stat.rsplit(')', 1)[1].split()
    memory = {line.split(':')[0]: float(line.split()[1]) / 1024 for line in status.splitlines()
              if line.startswith(('VmRSS', 'VmHWM'))}
    if 'VmRSS' not in memory or 'VmHWM' not in memory:
        return None  # a zombie (ended, not reaped yet): keep the last sample of it
    return {'cpu_s': (int(fields[11]) + int(fields[12])) / _TICK,
            'rss_mib': memory['VmRSS'], 'peak_rss_mib': memory['VmHWM']}


def param_args(params: Mapping[str, Any]) -> list[str]:
    """``--ros-args [--params-file F] -p k:=v ...`` for a parameter mapping (the key
    ``params_file`` names a ROS 2 parameter file; -p values override it)."""
    args = ['--ros-args']
    if PARAMS_FILE in params:
        args += ['--params-file', str(params[PARAMS_FILE])]
    for key, value in params.items():
        if key == PARAMS_FILE:
            continue
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ', '.join(repr(float(v)) for v in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{key}:={text}']
    return args


def slave_chunks(n_slaves: int, per_process: int) -> list[tuple[int, int]]:
    """Contiguous 1-based id ranges (first, last) of at most ``per_process`` slaves each, as
    even as possible."""
    groups = -(-n_slaves // max(1, per_process))
    bounds = [round(k * n_slaves / groups) for k in range(groups + 1)]
    return [(bounds[k] + 1, bounds[k + 1]) for k in range(groups)]


def slave_process_name(ids: list[int]) -> str:
    """``slave_4`` for one slave (the ``slave`` executable), ``slaves_1-3`` or
    ``slaves_1-3,7`` for a group."""
    return f'slave_{ids[0]}' if len(ids) == 1 else f'slaves_{topics.format_slave_ids(ids)}'


def split_evenly(ids: list[int], per_process: int) -> list[list[int]]:
    """``ids`` cut, in order, into the fewest groups of at most ``per_process``, as even as
    possible."""
    return [ids[first - 1:last] for first, last in slave_chunks(len(ids), per_process)]


@dataclass
class NodeProcess:
    """A started node."""

    name: str
    popen: subprocess.Popen
    log: IO[bytes]
    log_path: Path
    host: int = 0


class ProcessGroup:
    """The processes of one run; stopped together (also when one dies)."""

    def __init__(self, env: dict[str, str], log_dir: Path,
                 hosts: Callable[[int], tuple[list[str], dict[str, str]]] | None = None
                 ) -> None:
        self.env = env
        self.log_dir = log_dir
        self.hosts = hosts  # host index -> (command prefix, environment), for --hosts
        self.nodes: list[NodeProcess] = []
        self.usage: dict[str, dict[str, float]] = {}

    def sample_usage(self) -> None:
        """Keep each running process's CPU seconds and memory (from /proc; the last sample
        before it ends is what ``usage`` reports)."""
        for n in self.nodes:
            sample = process_usage(n.popen.pid)
            if sample is not None and n.popen.poll() is None:
                self.usage[n.name] = sample

    def start(self, name: str, package: str, exe: str, params: Mapping[str, Any],
              arguments: tuple[str, ...] = (), host: int = 0,
              prefix: tuple[str, ...] = (), env: Mapping[str, str] | None = None,
              ros_arguments: tuple[str, ...] = (), command: tuple[str, ...] = ()
              ) -> NodeProcess:
        """Start an executable (on emulated host ``host`` when the group has hosts), after
        ``prefix`` (e.g. ``realtime_prefix``), with ``env`` set over the group's (or the
        host's) environment and ``ros_arguments`` after the parameters (e.g. the swarm
        namespace's remaps). A ``command`` is started as it is instead (a program that is
        no ROS package's executable, e.g. the discovery server)."""
        host_prefix, base = self.hosts(host) if self.hosts is not None else ([], self.env)
        env = {**base, **(env or {})}
        log_path = self.log_dir / f'{name}.log'
        log = open(log_path, 'wb')
        program = list(command) or [str(executable(package, exe)), *arguments,
                                    *param_args(params), *ros_arguments]
        popen = subprocess.Popen([*host_prefix, *prefix, *program],
                                 env=env, stdout=log, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=_die_with_parent)
        node = NodeProcess(name, popen, log, log_path, host)
        self.nodes.append(node)
        return node

    def exited(self) -> list[tuple[str, int]]:
        """(name, exit code) of every process that has ended."""
        return [(n.name, n.popen.returncode) for n in self.nodes if n.popen.poll() is not None]

    def stop(self, grace: float = 5.0) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, to whatever is still running."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            running = [n for n in self.nodes if n.popen.poll() is None]
            if not running:
                break
            for n in running:
                try:
                    os.killpg(n.popen.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(n.popen.poll() is None for n in running):
                time.sleep(0.02)
        for n in self.nodes:
            n.log.close()

    def tail(self, name: str, lines: int = 5) -> str:
        """Last lines of a node's log (for error messages)."""
        for n in self.nodes:
            if n.name == name:
                n.log.flush()
                text = n.log_path.read_text(errors='replace').strip().splitlines()
                return '\n'.join(text[-lines:])
        return ''
