"""config/rins.yaml is exactly what the parameter specs render, and it loads cleanly."""

from pathlib import Path

from rins_bringup.config_file import render_default_config
from rins_bringup.run_config import RunOptions, build_run_config, effective_parameters
from rins_core.params import defaults

REPO = Path(__file__).resolve().parents[2]


def test_committed_config_is_the_rendered_defaults() -> None:
    # If this fails after changing a ParamSpec: .venv/bin/rins config --write config/rins.yaml
    assert (REPO / 'config' / 'rins.yaml').read_text() == render_default_config()


def test_config_file_gives_the_built_in_defaults() -> None:
    from rins_bringup.run_config import NODE_SPECS

    from_file = effective_parameters(REPO / 'config' / 'rins.yaml', RunOptions())
    assert from_file == {node: defaults(specs) for node, specs in NODE_SPECS.items()}
    build_run_config(REPO / 'config' / 'rins.yaml', RunOptions(hours=1.0))
