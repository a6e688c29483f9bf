"""controller/sweeps.py in one process: chunks, order, the progress bar, the streamed chunks."""

from __future__ import annotations

from controller.sweeps import chunk_size, chunks, run_sweep


def square_all(shared, part):
    return [shared["k"] * x * x for x in part]


def test_chunks_cover_the_items_in_order():
    assert chunks(list(range(7)), 3) == [(0, [0, 1, 2]), (3, [3, 4, 5]), (6, [6])]
    assert chunk_size(1000, 2) == 125 and chunk_size(3, 8) == 1


def test_sweep_streams_chunks_with_a_progress_bar(capsys):
    seen = []
    out = run_sweep(None, square_all, {"k": 2}, list(range(10)), chunk=4, progress=True,
                    on_chunk=lambda first, res: seen.append((first, res)))
    assert out == [2 * x * x for x in range(10)]
    assert seen == [(0, [0, 2, 8, 18]), (4, [32, 50, 72, 98]), (8, [128, 162])]
    err = capsys.readouterr().err
    assert "/10 [" in err and "trial/s" in err  # tqdm on stderr, counting trials
