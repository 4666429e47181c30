"""Campaign summary: Wilson interval, pass criteria, summarize, summary files and figures."""

from __future__ import annotations

import json

import pytest
from tolerances import ulps

from uam_fc.config import ConfigError
from uam_sitl.campaign.summary import (
    Criterion,
    metric_columns,
    metric_unit,
    parse_criterion,
    replay_commands,
    summarize,
    wilson_interval,
    write_summary,
)

SRC = "campaigns/x.yaml"


def row(run, *, status="ok", completed=True, kinds="", variant="", **extra) -> dict:
    """One row of the campaign row schema, metrics and vary.* from ``extra``."""
    failures = [{"kind": k, "t_s": 1.5, "detail": f"{k} detail"} for k in kinds.split(",") if k]
    r = {
        "run": run,
        "index": run,
        "grid": 0,
        "variant": variant,
        "seed": 10000 + run,
        "status": status,
        "completed": completed if status == "ok" else False,
        "failure_kinds": kinds,
        "failures": json.dumps(failures),
        "wall_time_s": 2.0 + run,
        "worker_host": "h",
        "worker_pid": 123,
    }
    if status == "error":
        r["error"] = "Traceback (most recent call last):\n  File x\nRuntimeError: boom"
    r.update(extra)
    return r


# -- Wilson ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "k, n, lo, hi",
    [
        # From the formula by hand: k=0 -> [0, z^2/(n+z^2)], k=n its mirror; k=5/10 symmetric about 0.5.
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        # Newcombe (1998), Stat. Med. 17:857, Table II, method 3 (Wilson score, no continuity correction).
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_known_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    # The references are printed to 4 decimals.
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_closed_forms_and_edges():
    z = 1.959963984540054
    # k = 0: the upper bound is z^2 / (n + z^2) (a few flops: 16 ulp).
    assert wilson_interval(0, 10)[1] == pytest.approx(z * z / (10 + z * z), rel=ulps(16))
    # The bounds at k = 0 and k = n are set exactly, not left to rounding.
    assert wilson_interval(0, 7)[0] == 0.0 and wilson_interval(7, 7)[1] == 1.0
    lo, hi = wilson_interval(3, 10)
    lo2, hi2 = wilson_interval(7, 10)
    assert lo == pytest.approx(1.0 - hi2, abs=ulps(16)) and hi == pytest.approx(1.0 - lo2, abs=ulps(16))
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # A wider z gives a wider interval.
    assert wilson_interval(5, 10, z=2.576)[0] < wilson_interval(5, 10)[0]
    for bad in ((-1, 10), (11, 10), (0, -1)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


# -- criteria ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, stat, metric, op, bound",
    [
        ("success_rate >= 0.98", "success_rate", None, ">=", 0.98),
        ("p95(ee_rms_error_m) <= 0.006", "p95", "ee_rms_error_m", "<=", 0.006),
        ("  median( hold_max_deviation_m )<2e-3 ", "median", "hold_max_deviation_m", "<", 0.002),
        ("count(contact_aborted) == 0", "count", "contact_aborted", "==", 0.0),
        ("max(contact_impact_peak_n) > -1.5", "max", "contact_impact_peak_n", ">", -1.5),
        ("min(real_time_factor) >= 10", "min", "real_time_factor", ">=", 10.0),
        ("mean(x) <= .5", "mean", "x", "<=", 0.5),
    ],
)
def test_parse_criterion_good(text, stat, metric, op, bound):
    c = parse_criterion(text, SRC, "pass[0]")
    assert (c.stat, c.metric, c.op, c.bound, c.text) == (stat, metric, op, bound, text.strip())


@pytest.mark.parametrize(
    "text, words",
    [
        ("success_rate >= 98", "fraction in 0..1"),
        ("p97(ee_rms_error_m) <= 1", "unknown statistic 'p97'"),
        ("p95(ee_rms_error_m) != 1", "unknown operator '!='"),
        ("p95(ee_rms_error_m) =< 1", "unknown operator '=<'"),
        ("p95(ee_rms_error_m) <= abc", "must be a number"),
        ("p95(ee_rms_error_m) <= nan", "must be a number"),
        ("p95(ee_rms_error_m) <= 1e999", "must be finite"),
        ("p95(ee rms) <= 1", "one metric name"),
        ("p95() <= 1", "one metric name"),
        ("p95(vary.world.wind.gust_std) <= 1", "sampled value"),
        ("count(diverged) <= -1", "a count is >= 0"),
        ("success_rate(x) >= 0.9", "takes no parentheses"),
        ("ee_rms_error_m <= 0.006", "cannot read criterion"),
        ("", "cannot read criterion"),
        (0.98, "a criterion is a string"),
        ({"success_rate": 0.98}, "a criterion is a string"),
    ],
)
def test_parse_criterion_bad(text, words):
    with pytest.raises(ConfigError) as e:
        parse_criterion(text, SRC, "pass[2]")
    msg = str(e.value)
    assert msg.startswith(f"{SRC}: pass[2]: ") and words in msg, msg


def test_criterion_evaluation():
    rows = [
        row(0, e_m=0.001),
        row(1, e_m=0.002),
        row(2, e_m=0.003, status="ok", completed=False, kinds="diverged"),
        row(3, status="error", e_m=None),
        row(4, e_m=float("nan"), kinds="force_limit,diverged", completed=False),
        row(5, status="timeout"),
    ]
    c = parse_criterion
    assert c("success_rate >= 0.3", SRC, "k").evaluate(rows) == (True, 2 / 6)
    assert c("success_rate > 0.34", SRC, "k").evaluate(rows) == (False, 2 / 6)
    # The median of the finite values 1, 2, 3 mm, NaN and None skipped (failed runs included).
    assert c("median(e_m) == 0.002", SRC, "k").evaluate(rows) == (True, 0.002)
    holds, v = c("p95(e_m) <= 0.0028", SRC, "k").evaluate(rows)
    # numpy "linear": position 0.95 * (3 - 1) = 1.9, so 0.002 + 0.9 * 0.001 (a few flops: 16 ulp).
    assert not holds and v == pytest.approx(0.0029, rel=ulps(16))
    assert c("max(e_m) <= 0.003", SRC, "k").evaluate(rows) == (True, 0.003)
    assert c("min(e_m) >= 0.001", SRC, "k").evaluate(rows) == (True, 0.001)
    assert c("mean(e_m) < 0.0021", SRC, "k").evaluate(rows)[0]
    assert c("count(diverged) == 2", SRC, "k").evaluate(rows) == (True, 2)
    assert c("count(contact_aborted) == 0", SRC, "k").evaluate(rows) == (True, 0)
    assert c("count(error) == 1", SRC, "k").evaluate(rows) == (True, 1)
    assert c("count(timeout) == 0", SRC, "k").evaluate(rows) == (False, 1)
    unknown = c("p95(no_such_metric_m) <= 1", SRC, "k")
    assert unknown.evaluate(rows) == (False, None)
    assert "no run has a metric 'no_such_metric_m'" in unknown.explain(rows)
    nan_only = Criterion(text="max(n_m) <= 1", stat="max", metric="n_m", op="<=", bound=1.0)
    assert nan_only.evaluate([row(0, n_m=float("nan"))]) == (False, None)
    assert "finite" in nan_only.explain([row(0, n_m=float("nan"))])
    assert c("success_rate >= 0", SRC, "k").evaluate([]) == (False, None)


# -- summarize --------------------------------------------------------------------------------
def _campaign_rows():
    return [
        row(
            3,
            variant="thesis",
            ee_rms_error_m=0.004,
            contact_force_rms_error_n=0.2,
            ablation="thesis",
            **{"vary.surface.tilt_deg": 30.0, "vary.world.wind.gust_std": 0.5},
        ),
        row(
            0,
            variant="thesis",
            ee_rms_error_m=0.001,
            contact_force_rms_error_n=None,
            ablation="thesis",
            **{"vary.surface.tilt_deg": 10.0, "vary.world.wind.gust_std": 0.1},
        ),
        row(
            1,
            variant="full",
            ee_rms_error_m=0.002,
            contact_force_rms_error_n=0.1,
            ablation="full",
            **{"vary.surface.tilt_deg": 20.0, "vary.world.wind.gust_std": 0.2},
        ),
        row(2, variant="full", status="error", **{"vary.surface.tilt_deg": 40.0, "vary.world.wind.gust_std": 0.9}),
        row(
            4,
            variant="full",
            completed=False,
            kinds="force_limit",
            ee_rms_error_m=0.003,
            contact_force_rms_error_n=float("nan"),
            ablation="full",
            **{"vary.surface.tilt_deg": 45.0, "vary.world.wind.gust_std": 0.7},
        ),
        row(5, variant="thesis", status="timeout", **{"vary.surface.tilt_deg": 5.0, "vary.world.wind.gust_std": 0.0}),
    ]


def test_summarize_counts_variants_and_worst_order():
    rows = _campaign_rows()
    crit = [
        parse_criterion(t, SRC, f"pass[{i}]")
        for i, t in enumerate(
            ["success_rate >= 0.5", "p95(ee_rms_error_m) <= 0.006", "count(force_limit) == 0", "max(typo_m) < 1"]
        )
    ]
    camp = {"name": "t", "file": "campaigns/t.yaml", "runs_total": 6, "seed": 10000, "out": "out/t"}
    s = summarize(rows, criteria=crit, rank_by="ee_rms_error_m", keep_worst=4, campaign=camp)
    assert s["campaign"] is camp
    assert (s["n"], s["n_ok"], s["n_success"], s["n_failed"]) == (6, 4, 3, 3)
    assert s["success_rate"] == 0.5 and s["wilson95"] == list(wilson_interval(3, 6))
    assert s["status"] == {"ok": 4, "error": 1, "timeout": 1}
    assert s["failure_kinds"] == {"force_limit": 1}
    # Metric columns: numbers only; not run/index/grid/seed/wall_time_s/worker_pid/vary.*, not strings.
    assert list(s["metrics"]) == ["ee_rms_error_m", "contact_force_rms_error_n"]
    ee = s["metrics"]["ee_rms_error_m"]
    assert ee["n"] == 4 and ee["max"] == 0.004 and ee["median"] == pytest.approx(0.0025, rel=ulps(16))
    assert s["metrics"]["contact_force_rms_error_n"]["n"] == 2  # None and NaN skipped
    # Variants in the order of their first run; error/timeout rows count as failures.
    assert list(s["variants"]) == ["thesis", "full"]
    th, fu = s["variants"]["thesis"], s["variants"]["full"]
    assert (th["n"], th["n_success"], fu["n"], fu["n_success"]) == (3, 2, 3, 1)
    assert fu["failure_kinds"] == {"force_limit": 1} and th["status"]["timeout"] == 1
    assert th["metrics"]["ee_rms_error_m"]["max"] == 0.004
    assert [(p["holds"], p["value"]) for p in s["pass"][:3]] == [(True, 0.5), (True, s["pass"][1]["value"]), (False, 1)]
    assert s["pass"][3]["holds"] is False and s["pass"][3]["value"] is None and "typo_m" in s["pass"][3]["note"]
    assert s["passed"] is False and any("typo_m" in n for n in s["notes"])
    # Worst: failures first (largest rank_by first, those without a value by run id), then successes.
    assert [w["run"] for w in s["worst"]] == [4, 2, 5, 3]
    w4, w2 = s["worst"][0], s["worst"][1]
    assert w4["failure_kinds"] == ["force_limit"] and w4["rank_value"] == 0.003
    assert w4["vary"] == {"surface.tilt_deg": 45.0, "world.wind.gust_std": 0.7}
    assert w4["failures"][0]["kind"] == "force_limit"
    assert w2["error"] == "RuntimeError: boom" and len(w2["replay"]) == 1
    assert w4["replay"] == replay_commands("campaigns/t.yaml", rows[4], "out/t")
    assert s["cost"]["n"] == 6 and s["cost"]["wall_time_total_s"] == sum(2.0 + i for i in range(6))
    assert s["cost"]["wall_time_median_s"] == 4.5
    assert s["key_metrics"] == ["ee_rms_error_m"]


def test_summarize_without_criteria_or_rows():
    s = summarize(_campaign_rows(), criteria=[], rank_by=None, keep_worst=2, campaign={"name": "x"})
    assert s["passed"] is True and s["pass"] == []
    assert [w["run"] for w in s["worst"]] == [2, 4]  # failed ones, by run id
    assert s["key_metrics"] == ["ee_rms_error_m", "contact_force_rms_error_n"]  # the default list
    assert "CAMPAIGN.yaml" in s["worst"][0]["replay"][0]
    empty = summarize(
        [], criteria=[parse_criterion("success_rate >= 0.9", SRC, "pass[0]")], rank_by="x_m", keep_worst=5, campaign={}
    )
    assert empty["n"] == 0 and empty["success_rate"] is None and empty["wilson95"] == [0.0, 1.0]
    assert empty["passed"] is False and empty["worst"] == [] and empty["metrics"] == {}


def test_summarize_rows_read_back_from_a_table():
    # A CSV read back gives NaN for empty cells: no variant, no failure kinds, no error.
    nan = float("nan")
    rows = [
        dict(row(0, a_m=1.0), variant=nan, failure_kinds=nan, failures=nan, error=nan),
        dict(row(1, status="error", a_m=nan), variant=nan, failure_kinds=nan, failures=nan),
    ]
    s = summarize(rows, criteria=[], rank_by="a_m", keep_worst=2, campaign={})
    assert list(s["variants"]) == [""] and s["failure_kinds"] == {}
    assert [(w["run"], w["failures"], w["error"]) for w in s["worst"]] == [(1, [], "RuntimeError: boom"), (0, [], None)]


def test_metric_columns_skip_schema_vary_and_non_numbers():
    rows = [
        row(0, a_m=1.0, flag=True, name="m", mixed=1.0, all_nan=float("nan"), **{"vary.k": 1.0}),
        row(1, a_m=None, flag=False, name="n", mixed="x", all_nan=None),
    ]
    assert metric_columns(rows) == ["a_m"]


def test_replay_commands():
    r = row(17, ablation="thesis")
    assert replay_commands("campaigns/c.yaml", r, "out/c") == [
        "uam-campaign campaigns/c.yaml --only 17 --keep all --out out/c/replay-17",
        "uam-sitl out/c/runs/17/mission.yaml --transport inproc --seed 10017 --ablation thesis "
        "--controller out/c/runs/17/controller.yaml",
    ]
    # No ablation recorded (an error row, or a run whose switches match no preset): the campaign command only.
    assert replay_commands("a b.yaml", row(3, status="error"), "o") == [
        "uam-campaign 'a b.yaml' --only 3 --keep all --out o/replay-3"
    ]


def test_metric_units():
    assert metric_unit("ee_rms_error_m") == ("mm", 1e3)
    assert metric_unit("contact_impact_peak_n") == ("N", 1.0)
    assert metric_unit("torque_estimate_rmse_nm") == ("N m", 1.0)
    assert metric_unit("contact_loss_fraction") == ("%", 100.0)
    assert metric_unit("real_time_factor") == ("", 1.0)


# -- files --------------------------------------------------------------------------------------
def test_write_summary_json_has_no_nan(tmp_path):
    rows = _campaign_rows()
    rows[0]["contact_loss_fraction"] = float("nan")
    rows[1]["contact_loss_fraction"] = 0.25
    crit = [
        parse_criterion("max(contact_loss_fraction) <= 0.5", SRC, "pass[0]"),
        parse_criterion("p95(missing_m) <= 1", SRC, "pass[1]"),
    ]
    s = summarize(
        rows,
        criteria=crit,
        rank_by="ee_rms_error_m",
        keep_worst=3,
        campaign={"name": "c", "file": "campaigns/c.yaml", "out": tmp_path, "seed": 1},
    )
    s["extra_nan"] = float("nan")
    write_summary(tmp_path, s)
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text)
    assert back["extra_nan"] is None and back["n"] == 6 and back["campaign"]["out"] == str(tmp_path)
    assert back["pass"][0] == {"text": "max(contact_loss_fraction) <= 0.5", "value": 0.25, "holds": True, "note": None}
    md = (tmp_path / "summary.md").read_text()
    assert "# Campaign c" in md and "Wilson" in md and 'method="linear"' in md
    assert "| `ee_rms_error_m` | mm | 4 | 2.5 | 3.85 | 4 |" in md  # metres shown in mm
    assert "| `contact_loss_fraction` | % | 1 | 25 | 25 | 25 |" in md
    assert "uam-campaign campaigns/c.yaml --only 4 --keep all" in md and "**FAILED**" in md
    assert "`force_limit`" in md and "RuntimeError: boom" in md and "missing_m" in md


def test_campaign_figures_write_pngs(tmp_path):
    from uam_sitl.campaign.campaign_figures import write_campaign_figures

    rows = _campaign_rows()
    for r, choice in zip(rows, ["a", "b", "a", "b", "a", "b"]):
        r["vary.payload.kind"] = choice
        r["vary.constant"] = 1.0  # not varied: no figure
    paths = write_campaign_figures(rows, tmp_path, metrics=["ee_rms_error_m", "not_a_metric"])
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "cdf_ee_rms_error_m.png",
            "vs_surface.tilt_deg.png",
            "vs_world.wind.gust_std.png",
            "vs_payload.kind.png",
            "success_vs_surface.tilt_deg.png",
            "success_vs_world.wind.gust_std.png",
        ]
    )
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 1000


def test_every_statistic_says_how_many_runs_it_is_over(tmp_path):
    """``n`` beside median / p95 / max: the runs with a finite value of that metric, overall and
    per variant, in summary.json and in both tables of summary.md."""
    s = summarize(_campaign_rows(), criteria=[], rank_by="ee_rms_error_m", keep_worst=0, campaign={"name": "c"})
    assert {m: st["n"] for m, st in s["metrics"].items()} == {"ee_rms_error_m": 4, "contact_force_rms_error_n": 2}
    assert [v["metrics"]["ee_rms_error_m"]["n"] for v in s["variants"].values()] == [2, 2]  # error/timeout: none
    assert [v["metrics"]["contact_force_rms_error_n"]["n"] for v in s["variants"].values()] == [1, 1]
    write_summary(tmp_path, s)
    md = (tmp_path / "summary.md").read_text()
    assert "| metric | unit | n | median | p95 | max |" in md
    assert "| `contact_force_rms_error_n` | N | 2 | 0.15 | 0.195 | 0.2 |" in md
    assert "`ee_rms_error_m` median / p95 (n) [mm]" in md
    assert "| 2.5 / 3.85 (2) |" in md and "| 2.5 / 2.95 (2) |" in md  # thesis [1, 4] mm, full [2, 3] mm
    # the sequencer's JSON columns are no metrics
    rows = [row(0, a_m=1.0, sequencer_warnings='["w"]', sequencer_failures="[]")]
    assert metric_columns(rows) == ["a_m"]
