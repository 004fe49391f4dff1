"""The README's snippets work as written: every YAML block is a valid scenario."""

from __future__ import annotations

from pathlib import Path
import re

import yaml

from swarm_teleop_core.scenario import parse_scenario

README = Path(__file__).resolve().parents[1] / 'README.md'


def test_every_yaml_block_of_the_readme_is_a_valid_scenario() -> None:
    blocks = re.findall(r'```yaml\n(.*?)```', README.read_text(), flags=re.S)
    assert blocks, 'the README shows no scenario'
    for block in blocks:
        scenario = parse_scenario(yaml.safe_load(block), 'README.md')
        assert scenario.n_slaves >= 2


def test_the_readme_points_at_nothing_outside_the_repository() -> None:
    text = README.read_text()
    assert '../shared' not in text
    for path in re.findall(r'`((?:config|bench|tests|src)/[^`\s*]+\.(?:yaml|py|md|json))`', text):
        assert (README.parent / path.split('::')[0]).exists(), path
