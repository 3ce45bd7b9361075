"""The speed table's arithmetic (the benchmarks themselves run on demand, never in the tests)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import speed_table  # noqa: E402


def test_the_speed_table_gives_ranges_and_counts_the_runs_that_meet_a_target():
    runs = [[("paper-n5 ideal channel against comms off", 0.80, "%"), ("links", 12.0, "links")],
            [("paper-n5 ideal channel against comms off", 0.70, "%"), ("links", 12.0, "links")],
            [("paper-n5 ideal channel against comms off", 0.76, "%"), ("links", 12.0, "links")]]
    lines = speed_table.table(runs).splitlines()
    assert lines[0] == "| what | 3 runs | unit | target |"
    assert lines[2] == "| paper-n5 ideal channel against comms off | 70% - 80% |  | >= 75%: met in 2 of 3 |"
    assert lines[3] == "| links | 12 | links |  |"


def test_each_round_of_interleaved_chunks_starts_one_further_along():
    import bench_env

    order = []
    fns = {k: (lambda k=k: order.append(k)) for k in "abc"}
    rates = bench_env.interleaved(fns, 0.003, chunk_s=0.001)
    chunks = [k for i, k in enumerate(order) if i == 0 or order[i - 1] != k]
    assert chunks[:12] == list("abc" + "abc" + "bca" + "cab")  # (one call each first, to warm up)
    assert set(rates) == set(fns) and all(r > 0 for r in rates.values())


def test_a_target_whose_row_was_not_measured_is_named(capsys):
    speed_table.table([[("paper-n5 ideal channel against comms off", 0.80, "%")]])
    err = capsys.readouterr().err
    assert "'paper-n5 ideal channel against comms off'" not in err
    assert "'batched_env B = 1024, comms off, one thread': no row of that name was measured" in err
