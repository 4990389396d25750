"""The recording script: English's diphone and triphone weights, coverage, the greedy choice,
script files and the `prompts` command."""

import itertools

import numpy as np
import pytest

from thinkhead_native.build import prompts
from thinkhead_native.errors import InputError
from thinkhead_native.prompts import main

I = prompts.SPEECH.index  # noqa: E741


def test_unit_weights_by_hand():
    # "AB" three times as frequent as "C": boundaries drawn from the first/last phone shares
    a, b, c = I("AA"), I("B"), I("CH")
    di, tri = prompts.unit_weights([[a, b], [c]], [3.0, 1.0])
    first = {a: 0.75, c: 0.25}
    last = {b: 0.75, c: 0.25}
    want_di = {(a, b): 3.0}
    for x, y in itertools.product(last, first):
        want_di[x, y] = want_di.get((x, y), 0.0) + 4.0 * last[x] * first[y]
    want_tri: dict = {}
    for x in last:
        want_tri[x, a, b] = 3.0 * last[x]
    for y in first:
        want_tri[a, b, y] = 3.0 * first[y]
    for x, y in itertools.product(last, first):
        want_tri[x, c, y] = want_tri.get((x, c, y), 0.0) + last[x] * first[y]
    expect_di, expect_tri = np.zeros_like(di), np.zeros_like(tri)
    for k, v in want_di.items():
        expect_di[k] = v
    for k, v in want_tri.items():
        expect_tri[k] = v
    np.testing.assert_allclose(di, expect_di / 7.0, atol=1e-12)  # 3 + 4 boundaries
    np.testing.assert_allclose(tri, expect_tri / 7.0, atol=1e-12)  # 3 * 2 phones + 1


def test_english_units_are_weights_of_english():
    u = prompts.english_units()
    assert u.diphones.shape == (39, 39) and u.triphones.shape == (39, 39, 39)
    assert u.diphones.sum() == pytest.approx(1.0) and u.triphones.sum() == pytest.approx(1.0)
    assert u.words > 30000 and u.pronounced_share > 0.9
    # "the" makes DH-AH one of the ten commonest diphones; ZH-ZH never occurs inside a word
    assert u.diphones[I("DH"), I("AH")] >= np.sort(u.diphones, axis=None)[-10]
    assert u.diphones[I("ZH"), I("ZH")] < u.diphones.mean() / 10


def _naive_greedy(items, n, units):
    di, tri, out = set(), set(), []
    left = list(range(len(items)))
    for _ in range(min(n, len(items))):

        def gain(k):
            d, t = prompts.units_of(items[k][1])
            return sum(units.diphones[x] for x in d - di) + sum(units.triphones[x] for x in t - tri)

        best = max(left, key=lambda k: (gain(k), -k))
        left.remove(best)
        d, t = prompts.units_of(items[best][1])
        di |= d
        tri |= t
        out.append(items[best])
    return out


def test_greedy_select_matches_the_plain_greedy_rule(rng):
    w = rng.random((39, 39))
    t = rng.random((39, 39, 39))
    units = prompts.EnglishUnits(w / w.sum(), t / t.sum(), 0, 1.0)
    items = [
        (prompts.Prompt(f"s{i}", "x"), [prompts.SPEECH[j] for j in rng.integers(0, 39, rng.integers(3, 12))])
        for i in range(40)
    ]
    items.append((prompts.Prompt("dup", "x"), list(items[0][1])))  # adds nothing after s0
    got = prompts.greedy_select(items, 15, units)
    assert [p.id for p, _ in got] == [p.id for p, _ in _naive_greedy(items, 15, units)]
    shares = [prompts.coverage(got[:k], units).triphone_share for k in range(1, 16)]
    assert all(b >= a for a, b in zip(shares, shares[1:]))


def test_read_script_ids_and_errors(tmp_path):
    f = tmp_path / "s.txt"
    f.write_text("# a header\n\nmy_01\tHello there.\nGood morning.\n")
    got = prompts.read_script(f)
    assert [(p.id, p.text) for p in got] == [("my_01", "Hello there."), ("p0002", "Good morning.")]
    f.write_text("a\tOne.\na\tTwo.\n")
    with pytest.raises(InputError, match=r"s.txt:2: the id 'a' is used twice"):
        prompts.read_script(f)
    f.write_text("../x\tOne.\n")
    with pytest.raises(InputError, match=r"s.txt:1: id '../x'"):
        prompts.read_script(f)
    f.write_text("# only\n")
    with pytest.raises(InputError, match="no prompts"):
        prompts.read_script(f)


def test_unpronounceable_prompt_names_its_line(tmp_path):
    f = tmp_path / "s.txt"
    f.write_text("Hello there.\nThe zqxwv is here.\n")
    with pytest.raises(InputError, match=r"s.txt:2: cannot pronounce 'zqxwv'"):
        prompts.pronounced(prompts.read_script(f))
    items, dropped = prompts.pronounced(prompts.read_script(f), strict=False)
    assert len(items) == 1 and len(dropped) == 1


def test_shipped_script_is_the_greedy_choice_from_the_shipped_pool(tmp_path, capsys):
    out = tmp_path / "script.txt"
    assert main(["select", "-n", "200", "-o", str(out)]) == 0
    shipped = prompts.read_script(prompts.SCRIPT_FILE)
    assert [p.id for p in prompts.read_script(out)] == [p.id for p in shipped]
    assert "Copyright 2003 Carnegie Mellon University" in prompts.SCRIPT_FILE.read_text()
    items, _ = prompts.pronounced(shipped)
    pool, _ = prompts.pronounced(prompts.read_script(prompts.POOL_FILE), strict=False)
    chosen = prompts.coverage(items)
    in_order = prompts.coverage(pool[:200])
    assert chosen.diphone_share > in_order.diphone_share and chosen.triphone_share > in_order.triphone_share
    assert chosen.phones == 39


@pytest.mark.corpus
def test_coverage_command_reads_scripts_and_grid_corpora(corpus_dir, capsys):
    assert main(["coverage", str(prompts.SCRIPT_FILE), str(corpus_dir), "--json", "-"]) == 0
    import json

    got = json.loads(capsys.readouterr().out)
    script, grid = got[str(prompts.SCRIPT_FILE)], got[str(corpus_dir)]
    assert script["sentences"] == 200 and grid["sentences"] == len((corpus_dir / "ids.txt").read_text().split())
    # GRID's 51 words hold few of English's units; its letters are spoken as in GRID ("zed")
    assert grid["phones"] < 39 and grid["triphone_share"] < script["triphone_share"] / 3


def test_table_command(capsys):
    assert main(["table", "--sizes", "5,10"]) == 0
    out = capsys.readouterr().out
    assert "| greedy 5 | 5 |" in out and "| greedy 10 | 10 |" in out and "the whole pool" in out


def test_token_shares_count_occurrences():
    p = prompts.Prompt("x", "x")
    script = [(p, ["AA", "B", "CH"])]
    text = [(p, ["AA", "B", "AA", "B", "CH"])]  # diphones AA-B twice, B-AA, B-CH; triphones 3
    di, tri = prompts.token_shares(script, text)
    assert di == pytest.approx(3 / 4) and tri == pytest.approx(1 / 3)


@pytest.mark.corpus
def test_coverage_against_a_text(corpus_dir, capsys):
    free = prompts.SCRIPT_FILE.parent / "free_text.txt"
    assert main(["coverage", str(prompts.SCRIPT_FILE), str(corpus_dir), "--against", str(free), "--json", "-"]) == 0
    import json

    got = json.loads(capsys.readouterr().out)
    script, grid = got[str(prompts.SCRIPT_FILE)]["against"], got[str(corpus_dir)]["against"]
    assert script["triphone_share"] > 2 * grid["triphone_share"] and script["diphone_share"] > grid["diphone_share"]
