"""rins compare draws its figures side by side (a forked child each): the files of one by one."""

import os
from pathlib import Path

import numpy as np
import pytest

from rins_bringup.batch_cli import draw_side_by_side
from rins_bringup.plots import new_figure


def _draw(path: Path, seed: int) -> None:
    fig = new_figure((4, 3))
    ax = fig.subplots()
    ax.plot(np.random.default_rng(seed).normal(size=500))
    fig.savefig(path, dpi=60)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason='side by side needs two cores')
def test_figures_side_by_side_are_the_files_drawn_in_turn(tmp_path: Path) -> None:
    for way in ('turn', 'side'):
        (tmp_path / way).mkdir()
    for seed in range(3):
        _draw(tmp_path / 'turn' / f'{seed}.png', seed)
    pid = os.getpid()
    draw_side_by_side([(tmp_path / 'side' / f'{seed}.png',
                        lambda seed=seed: _draw(tmp_path / 'side' / f'{seed}.png', seed))
                       for seed in range(3)])
    assert os.getpid() == pid  # the children are gone, the caller goes on
    for seed in range(3):
        assert (tmp_path / 'side' / f'{seed}.png').read_bytes() == \
            (tmp_path / 'turn' / f'{seed}.png').read_bytes()


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason='side by side needs two cores')
def test_a_figure_that_fails_in_its_child_is_an_error_naming_it(tmp_path: Path) -> None:
    def failing() -> None:
        raise ValueError('no data')

    with pytest.raises(RuntimeError, match='bad.png'):
        draw_side_by_side([(tmp_path / 'good.png', lambda: _draw(tmp_path / 'good.png', 1)),
                           (tmp_path / 'bad.png', failing)])
    assert (tmp_path / 'good.png').is_file()
