"""``experiment SCENARIO.yaml --out DIR``: one multi-process run, recorded and analysed.

The executable's entry point. The run is made of: ``cli`` (the options), ``runconfig`` (the
run configuration they and the scenario make, built and validated once), ``launch_plan``
(which processes to start, a pure function of the configuration), ``session`` (starting,
recording, supervising with ``supervisor``, stopping) and ``report`` (metrics.json, figures,
the summary); ``run_files`` holds what the run reads and writes in its folder.
"""

from __future__ import annotations

import os
import sys

from swarm_teleop_core.cli.common import friendly_errors

from . import session
from .cli import build_parser, parse_config
from .session import EXIT_INTERRUPTED


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        code = session.run(parse_config(argv, parser))
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    if session.TEARDOWN_BLOCKED:  # the interpreter's exit would wait on the blocked DDS call
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())
