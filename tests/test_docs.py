"""The README's and docs/'s snippets work as written: every YAML block is a valid scenario,
every command runs an installed executable with real options, every path and link exists."""

from __future__ import annotations

from pathlib import Path
import re

import yaml

from swarm_teleop_core.scenario import parse_scenario

README = Path(__file__).resolve().parents[1] / 'README.md'
DOCS = [README, *sorted((README.parent / 'docs').glob('*.md')),
        README.parent / 'bench' / 'README.md']


def _all_text() -> str:
    return '\n'.join(doc.read_text() for doc in DOCS)


def test_every_yaml_block_of_the_docs_is_a_valid_scenario() -> None:
    blocks = re.findall(r'```yaml\n(.*?)```', _all_text(), flags=re.S)
    assert blocks, 'the docs show no scenario'
    for block in blocks:
        scenario = parse_scenario(yaml.safe_load(block), 'docs')
        assert scenario.n_slaves >= 2


def test_the_docs_point_at_nothing_outside_the_repository() -> None:
    for doc in DOCS:
        text = doc.read_text()
        assert '../shared' not in text, doc
        quoted = r'`((?:config|bench|tests|src|docs)/[^`\s*]+\.(?:yaml|py|md|json))`'
        for path in re.findall(quoted, text):
            assert (README.parent / path.split('::')[0]).exists(), (doc, path)
        for link in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', text):  # markdown links
            if not re.match(r'[a-z]+://', link):
                assert (doc.parent / link).exists(), (doc, link)


def test_the_readme_is_short_with_a_table_of_contents() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 300 and '## Contents' in text


ROOT = README.parent
ARGPARSE_TOOLS = {'experiment', 'design', 'replot', 'compare'}  # they answer --help


def _readme_commands() -> list[tuple[str, str, list[str]]]:
    """(package, executable, arguments) of every ``ros2 run`` and ``install/...`` command in
    the README's bash blocks (continuation lines joined, comments and redirections cut)."""
    import shlex
    found = []
    for block in re.findall(r'```bash\n(.*?)```', _all_text(), flags=re.S):
        for line in block.replace('\\\n', ' ').splitlines():
            for part in re.split(r'\s(?:&&|;|&)(?:\s|$)|\s&$', line):
                words = shlex.split(re.sub(r'\s>\s*\S+', ' ', part), comments=True)
                words = [w for w in words if w not in ('sudo', '-E')]
                if words[:2] == ['ros2', 'run'] and len(words) >= 4:
                    found.append((words[2], words[3], words[4:]))
                elif words and re.match(r'install/(\w+)/lib/\1/\w+$', words[0]):
                    package, _lib, _same, exe = words[0].split('/')[1:]
                    found.append((package, exe, words[1:]))
    return found


def _help(package: str, exe: str) -> str:
    import os
    import subprocess
    path = ROOT / 'install' / package / 'lib' / package / exe
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    done = subprocess.run([str(path), '--help'], capture_output=True, text=True, timeout=60,
                          env=env)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _source(package: str) -> str:
    files = list((ROOT / 'src' / package).rglob('*.py'))
    files += list((ROOT / 'src' / 'swarm_ros_common').rglob('*.py'))  # shared parameters
    return '\n'.join(f.read_text() for f in files)


def test_every_command_of_the_readme_runs_an_installed_executable_with_real_options() -> None:
    commands = _readme_commands()
    assert len(commands) >= 10, commands
    helps: dict[str, str] = {}
    for package, exe, arguments in commands:
        setup = (ROOT / 'src' / package / 'setup.py').read_text()
        assert re.search(rf"'{exe} = ", setup), f'{package}/{exe}: no such console script'
        assert (ROOT / 'install' / package / 'lib' / package / exe).is_file(), (package, exe)
        ros_args = arguments.index('--ros-args') if '--ros-args' in arguments else None
        own = arguments[:ros_args]
        options = [w.strip('[]').split('=')[0] for w in own if w.strip('[').startswith('--')]
        if exe in ARGPARSE_TOOLS:
            text = helps.setdefault(exe, _help(package, exe))
        else:
            text = _source(package)
        for option in options:
            assert option in text, f'README: {exe} has no option {option}'
        if ros_args is not None:
            rest = arguments[ros_args + 1:]
            for flag, value in zip(rest, rest[1:]):
                if flag == '-p':
                    name = value.split(':=')[0]
                    assert name == 'use_sim_time' or f"'{name}'" in _source(package), \
                        f'README: {package}/{exe} declares no parameter {name}'
                elif flag == '--params-file':
                    assert (ROOT / value).is_file(), value
        for word in own:
            if re.match(r'(config|bench|tests)/\S+\.(yaml|py|json)$', word):
                assert (ROOT / word).is_file(), f'README: {word} does not exist'


def test_the_readmes_make_targets_exist() -> None:
    targets = set(re.findall(r'^([a-z-]+):', (ROOT / 'Makefile').read_text(), flags=re.M))
    for target in re.findall(r'^make ([a-z-]+)', _all_text(), flags=re.M):
        assert target in targets, f'README: no make target {target}'
