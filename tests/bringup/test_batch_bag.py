"""A batch bag written by its writer thread is the bag written in the caller, byte for byte."""

from pathlib import Path

from rins_bringup.bag import bag_topics, read_raw
from rins_bringup.batch_bag import BatchBagSink
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import OutputChunk, run_batch
from rins_core.config import sample_period_ns


def test_threaded_bag_equals_the_bag_written_in_the_caller(tmp_path: Path) -> None:
    config = build_run_config(None, RunOptions(hours=0.05, output_rate_hz=10.0))
    chunks: list[OutputChunk] = []
    run_batch(config, chunk=4000, on_chunk=chunks.append, keep_imu=True)
    origin = tuple(float(x) for x in config.scenario.position(0.0))
    bags = {}
    for name in ('threaded', 'direct'):
        sink = BatchBagSink(tmp_path / name, period_ns=sample_period_ns(config.rate_hz),
                            origin=origin, record_imu=True,  # type: ignore[arg-type]
                            C_m_p=config.C_m_p)
        for out in chunks:
            if name == 'threaded':
                sink(out)
            else:
                sink.write(out)
        sink.close()
        bags[name] = tmp_path / name
    threaded = (bags['threaded'] / 'threaded_0.mcap').read_bytes()
    direct = (bags['direct'] / 'direct_0.mcap').read_bytes()
    assert threaded == direct
    n = config.n_samples
    topics = bag_topics(bags['threaded'])
    assert topics['/imu/data_raw'][1] == n and topics['/turntable/joint_states'][1] == n + 1
    assert topics['/nav/fix'][1] == n // config.output_every
    assert sum(1 for _ in read_raw(bags['threaded'])) == sum(c for _, c in topics.values())


def test_compare_bags_equal_the_single_runs_bags_with_the_filter(tmp_path: Path) -> None:
    """
    rins compare writes both mountings from one truth (``execute_mountings``): its bags are
    the bags of each mounting's own run (``execute_run``), byte for byte, with the filter's
    covariances and the alignment's NO_FIX fixes (the first merge of the two paths lost them).
    """
    import io

    from rins_bringup.batch_cli import execute_mountings, execute_run
    from rins_bringup.progress import Progress

    configs = {mount: build_run_config(None, RunOptions(
        mount=mount, hours=0.01, start='align', align_minutes=2.0, output_rate_hz=10.0))
        for mount in ('traditional', 'body_diagonal')}
    together = tmp_path / 'together'
    together.mkdir()
    bar = Progress(sum(c.n_samples for c in configs.values()), rate_hz=100.0, runs=2,
                   stream=io.StringIO())
    execute_mountings(configs, together, False, bar)
    for mount, config in configs.items():
        alone = tmp_path / f'alone_{mount}'
        execute_run(config, str(alone), False)
        fixes = bag_topics(alone)['/nav/fix'][1]
        # Every output of the 2 min alignment (NO_FIX) and of the navigation after it.
        assert fixes == config.n_samples // config.output_every
        assert (alone / f'alone_{mount}_0.mcap').read_bytes() == \
            (together / f'bag_{mount}' / f'bag_{mount}_0.mcap').read_bytes()
