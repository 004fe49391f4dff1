"""The ``experiment`` command line: its options, parsed into a ``RunConfig``."""

from __future__ import annotations

import argparse

from swarm_ros_common import EXECUTORS
from swarm_teleop_core import topics
from swarm_teleop_core.anytime import DEFAULT_BUDGET
from swarm_teleop_core.controllers import CONTROLLERS
from swarm_teleop_core.world.pacer import OVERLOAD_POLICIES

from .drive import DRIVES
from .middleware import DISCOVERY_MODES, FASTDDS, RMWS
from .runconfig import PLANTS, RunConfig, UsageError

DESCRIPTION = """\
``experiment SCENARIO.yaml --out DIR``: one multi-process run, recorded and analysed.

Starts the world simulator, one process per slave and the master bridge (the executables
``ros2 run`` starts), records every topic to ``DIR/run.mcap``, shows progress, stops everything
at the end, on Ctrl-C or when a node dies, and writes ``DIR/metrics.json`` and ``DIR/*.png``.

``--drive twist|joy|keyboard|wrench`` makes it an operator's session: realtime, the design
made for the realtime loop, the bridge listening to the device, open-ended until the operator
ends it (``q`` on the keyboard, Ctrl-C) unless ``--duration`` is given.
"""


def build_parser() -> argparse.ArgumentParser:
    """Every option of ``experiment``."""
    parser = argparse.ArgumentParser(prog='experiment', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--out', required=True, help='output directory (refused when it holds '
                        'another run, unless --overwrite)')
    parser.add_argument('--overwrite', action='store_true',
                        help="replace the run already in --out (its bag, metrics, figures "
                        'and logs)')
    parser.add_argument('--controller', choices=CONTROLLERS, default='tree_connectivity')
    parser.add_argument('--mode', choices=topics.CLOCK_MODES, default=None,
                        help='clock mode (default lockstep; realtime with --drive)')
    parser.add_argument('--drive', choices=DRIVES, default=None,
                        help="an operator's session: realtime, the bridge listening to this "
                        'device (twist: /cmd_vel; joy: /joy; keyboard: this terminal; wrench: '
                        '/master/wrench_input), open-ended unless --duration; see README, '
                        '"Driving the swarm"')
    parser.add_argument('--plant', choices=PLANTS, default='sim',
                        help='what the swarm drives: sim (the simulator, default), emulated '
                        '(emulated differential-drive robots seen by emulated motion capture, '
                        'in realtime), robots (real robots: --robots FILE; no plant is '
                        'started); see docs/robots.md')
    parser.add_argument('--robots', default=None, metavar='FILE',
                        help='--plant robots: YAML mapping slave ids to bodies, pose and '
                        'command topics, model and limits (docs/robots.md)')
    parser.add_argument('--hardware-faults', default='', metavar='SPEC',
                        help='--plant emulated: faults injected into the emulated hardware, '
                        '"K:kind:start:duration;..." with kind dropout (the motion capture '
                        'loses robot K), frozen, nan (its pose) or stuck_wheel, times in s '
                        '(docs/safety.md)')
    parser.add_argument('--keys', default='wasd', choices=('wasd', 'twist_keyboard'),
                        help='--drive keyboard: key layout (default wasd; twist_keyboard: '
                        "teleop_twist_keyboard's)")
    parser.add_argument('--speed', type=float, default=0.5,
                        help='--drive keyboard: speed of a key press [m/s] (the bridge asks '
                        '5 N per m/s, saturated at f_bar)')
    parser.add_argument('--force', action='store_true',
                        help='run a design that failed its sampled-stability check')
    parser.add_argument('--duration', type=float, default=None,
                        help='override the scenario\'s sim.duration [s]; the design is made '
                        'for it (design: auto wants the swarm settled within the time left '
                        'after the last push, so a shorter run can get a slower design), '
                        'except with --drive, whose design never depends on it')
    parser.add_argument('--budget', type=float, default=DEFAULT_BUDGET, metavar='SECONDS',
                        help='wall seconds the design search may take (default '
                        f'{DEFAULT_BUDGET:g}); a design in the design cache costs none')
    parser.add_argument('--namespace', default=topics.ROOT, metavar='NS',
                        help='the swarm namespace: every node, topic and the clock under NS '
                        '(e.g. /fleet_a, so that two swarms share a domain; default: /)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID)')
    parser.add_argument('--timeout', type=float, default=None,
                        help='wall-clock limit [s] (default 60 + 30 x duration)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--relay-drop', type=float, default=0.0,
                        help='fault injection: probability that a relayed pose is dropped')
    parser.add_argument('--relay-delay', type=int, default=None, metavar='D',
                        help='fault injection: relayed poses arrive D periods late; the design '
                        'is made for D too (default: no injected delay, the design for the '
                        "scenario's control.relay_delay_steps)")
    parser.add_argument('--design-relay-delay', type=int, default=None, metavar='D',
                        help='design for relays D periods late whatever is injected (e.g. 0 to '
                        'run the delay-blind design against --relay-delay)')
    parser.add_argument('--fault-seed', type=int, default=0, help='seed of the drops')
    parser.add_argument('--slaves-per-process', type=int, default=None, metavar='K',
                        help='compose K slave nodes per slave_group process (1: one `slave` '
                        'process each; default: N / cores, rounded up)')
    parser.add_argument('--executor', choices=EXECUTORS, default='events',
                        help='executor of every node process (default: events)')
    parser.add_argument('--rt-priority', type=int, default=0, metavar='P',
                        help='run the world, the slaves and the bridge under SCHED_FIFO at '
                        'priority P (1..99; needs root or an rtprio limit; default 0: off)')
    parser.add_argument('--monitor-every', type=int, default=1, metavar='M',
                        help='publish monitoring topics (controller state, world status, '
                        'markers) every M steps; control topics go out every step')
    parser.add_argument('--on-overload', choices=OVERLOAD_POLICIES, default='slow',
                        help='realtime: when forces come later than a period, slow the world '
                        'down until they are in time (default), stop the run, or only warn')
    parser.add_argument('--latency', type=float, default=None, metavar='SECONDS',
                        help='realtime: the pose -> force p99 to design for (default: as '
                        'measured by earlier runs of this layout on this host, else 18.6 ms)')
    parser.add_argument('--calibrate', type=float, default=0.0, metavar='SECONDS',
                        help='realtime: measure the pose -> force latency first, in a run of '
                        'SECONDS (in OUT/calibration), and design for it')
    parser.add_argument('--on-latency', choices=('warn', 'fail'), default='warn',
                        help='realtime: when the run measured a p99 above what the design '
                        'covered, warn (default) or fail (exit 1)')
    parser.add_argument('--live', type=int, nargs='?', const=8765, default=None,
                        metavar='PORT', help='serve the run live to Foxglove on '
                        'ws://localhost:PORT (default 8765; see docs/runs.md, "Viewing a run")')
    parser.add_argument('--tolerate-slave-death', action='store_true',
                        help='a slave that dies is recorded and the run goes on without it '
                        '(the world applies zero force for it); default: stop the run')
    parser.add_argument('--margin-stop', type=float, default=None, metavar='FRACTION',
                        help='the watchdog\'s stop margin, a fraction of r (default 0.03; '
                        'the warning margin is raised to it when below)')
    parser.add_argument('--stale-frames', type=int, default=None, metavar='K',
                        help='robot plants: the motion-capture frames a robot may miss that '
                        'the others got before its bridge stops it and raises the e-stop '
                        '(default 3 on robots, 5 emulated; 0: off; docs/safety.md)')
    parser.add_argument('--no-safety', action='store_true',
                        help='run without the safety watchdog (its e-stop on stale poses, '
                        'short margins, silent or dead slaves: docs/safety.md)')
    parser.add_argument('--hosts', type=int, default=None, metavar='K',
                        help='run across K emulated hosts (network namespaces on a private '
                        'bridge; needs root): the world, bridge and recorder on host 0, the '
                        'slaves on hosts 1..K-1 (see docs/deploying.md)')
    parser.add_argument('--host-map', default=None, metavar='FILE',
                        help='with --hosts: YAML "hosts: {1: [1, 2], 2: \'3-6\'}" saying '
                        'which slaves run on which host (default: contiguous blocks)')
    parser.add_argument('--rmw', choices=tuple(RMWS), default=FASTDDS, metavar='NAME',
                        help='the middleware, as RMW_IMPLEMENTATION names it: '
                        f'{", ".join(RMWS)} (default {FASTDDS}; refused, naming the package '
                        'to install, when not installed; see docs/deploying.md)')
    parser.add_argument('--discovery', choices=DISCOVERY_MODES, default='simple',
                        help='Fast DDS discovery: simple (every participant announces itself '
                        'to every other, by multicast; the default) or server (the run starts '
                        'one Fast DDS discovery server, on host 0 with --hosts, and every '
                        'process is its client)')
    parser.add_argument('--discovery-server', default=None, metavar='ADDRESS[:PORT]',
                        help='with --discovery server: where the server listens (default: '
                        "127.0.0.1, or host 0's address with --hosts; port 11811 + the "
                        'domain id)')
    parser.add_argument('--no-multicast', action='store_true',
                        help='with --hosts: the emulated network forwards no multicast (as '
                        'many Wi-Fi access points), so simple discovery cannot cross hosts')
    parser.add_argument('--startup-timeout', type=float, default=120.0, metavar='S',
                        help='wall seconds for every process to be discovered and matched '
                        'before the run is given up, naming what was not seen (default 120)')
    return parser


def parse_config(argv: list[str] | None = None,
                 parser: argparse.ArgumentParser | None = None) -> RunConfig:
    """The run configuration of a command line: a bad combination of options is a usage
    error (argparse's message and exit code 2); a bad scenario or host map raises
    ``SwarmTeleopError``."""
    parser = parser or build_parser()
    args = parser.parse_args(argv)
    try:
        return RunConfig.from_args(args)
    except UsageError as exc:
        parser.error(str(exc))
