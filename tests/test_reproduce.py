"""`run_reproduce` (quick mode): figures, results.json and report.md."""

import json
import math
import re

import pytest

from avnsi_gym.experiments.reproduce import run_reproduce

REQUIRED = {
    "task1": (
        "t5_median_s",
        "t1_median_s",
        "t5_median_no_adapt_s",
        "t1_median_no_adapt_s",
        "t5_iqr_s",
        "adapt_faster_fraction",
        "max_error_during_input_px",
    ),
    "task2": ("rms_px", "rms_no_adapt_px", "max_px", "max_no_adapt_px"),
}
EXPECTED_AXES = {
    "task1_error_intent": 2,
    "task1_image_trajectory": 1,
    "task1_ablation": 2,
    "task1_settling": 2,
    "task2_error_intent": 2,
    "task2_image_trajectory": 2,
    "task2_joint_angles": 6,
    "task2_error_comparison": 2,
    "sensitivity_L_z": 2,
}


def _finite(v):
    if isinstance(v, list):
        return len(v) > 0 and all(_finite(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    returned = run_reproduce(out, quick=True, progress=False)
    return out, returned


def test_results_json_has_the_paper_numbers(quick_run):
    out, returned = quick_run
    res = json.loads((out / "results.json").read_text())
    assert res["sim_mode"] == "kinematic"
    assert res["cameras"] == 3 and res["seeds"] == [0, 1, 2]
    for section, keys in REQUIRED.items():
        for key in keys:
            assert _finite(res[section][key]), (section, key, res[section][key])
    assert len(res["task1"]["t5_iqr_s"]) == 2
    assert res["task1"]["t5_iqr_s"][0] <= res["task1"]["t5_median_s"] <= res["task1"]["t5_iqr_s"][1]
    assert 0.0 <= res["task1"]["adapt_faster_fraction"] <= 1.0
    assert res["task1"]["t1_median_s"] >= res["task1"]["t5_median_s"]
    assert res["task2"]["max_px"] >= res["task2"]["rms_px"] > 0
    lo, hi = res["task2"]["rms_median_ci_px"]  # bootstrap CI of the median over the cameras
    assert lo <= res["task2"]["rms_px"] <= hi
    # the tracking feed-forward removes most of the proportional law's lag
    assert 0 < res["task2"]["rms_feedforward_px"] < 0.5 * res["task2"]["rms_px"]
    if res["task1"]["t5_median_ci_s"] is not None:
        lo, hi = res["task1"]["t5_median_ci_s"]
        assert lo <= res["task1"]["t5_median_s"] <= hi
    # the null-space input does not disturb the image task in the kinematic model
    assert res["task1"]["max_error_during_input_px"] < 1.0
    assert res["task1"]["seed0"]["adaptive"]["max_error_during_input_px"] is not None  # the run covers the input
    assert returned["task1"]["t5_median_s"] == pytest.approx(res["task1"]["t5_median_s"])


def test_l_z_sensitivity_rows(quick_run):
    """One row per L_z factor on the same cameras; the factor-1 row is the main runs, the others differ."""
    out, _ = quick_run
    res = json.loads((out / "results.json").read_text())
    rows = res["sensitivity"]["L_z"]
    assert [r["factor"] for r in rows] == [0.5, 1.0, 2.0]
    main = rows[1]
    assert main["task1_L_z"] == res["setup"]["task1"]["L_z"] and main["task2_L_z"] == res["setup"]["task2"]["L_z"]
    assert main["task1_t5_median_s"] == res["task1"]["t5_median_s"]
    assert main["task2_rms_px"] == res["task2"]["rms_px"]
    assert main["task1_adapt_faster_fraction"] == res["task1"]["adapt_faster_fraction"]
    assert main["task2_depth_ratio_median"] == res["task2"]["depth_ratio_median"]
    for r in rows:
        assert r["task2_L_z"] == pytest.approx(r["factor"] * main["task2_L_z"])
        for key in ("task1_t5_median_s", "task2_rms_px", "task2_max_px", "task2_depth_ratio_median"):
            assert _finite(r[key]), (r["factor"], key, r[key])
    # the gain changes the runs: a larger L_z raises z_hat further in the first convergence
    ratios = [r["task2_depth_ratio_median"] for r in rows]
    assert len(set(ratios)) == 3


def test_figures_exist_with_their_axes(quick_run):
    out, _ = quick_run
    res = json.loads((out / "results.json").read_text())
    figs = res["figures"]
    assert set(figs) == set(EXPECTED_AXES)
    for name, n_axes in EXPECTED_AXES.items():
        f = out / figs[name]["file"]
        assert f.suffix == ".png" and f.stat().st_size > 10_000, name
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert figs[name]["axes"] == n_axes, (name, figs[name]["axes"])


def test_report_links_every_png_and_quotes_the_paper(quick_run):
    out, _ = quick_run
    report = (out / "report.md").read_text()
    linked = set(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", report))
    pngs = {p.name for p in out.glob("*.png")}
    assert pngs and pngs <= linked, pngs - linked
    assert linked <= pngs, linked - pngs
    res = json.loads((out / "results.json").read_text())
    # numbers come from the results, the paper's beside them
    assert f"{res['task1']['t5_median_s']:.2f} s" in report
    assert f"{res['task2']['rms_px']:.2f} px" in report
    assert "1.6 s" in report and "27 px" in report
    assert "## Sensitivity to the depth adaptation gain L_z" in report
    for row in res["sensitivity"]["L_z"]:
        assert f"{row['task2_rms_px']:.2f} px" in report


def test_bad_arguments_raise(tmp_path):
    with pytest.raises(ValueError, match="sim_mode"):
        run_reproduce(tmp_path, sim_mode="teleport", quick=True, progress=False)
    with pytest.raises(ValueError, match="cameras"):
        run_reproduce(tmp_path, cameras=0, quick=True, progress=False)
    assert not (tmp_path / "results.json").exists()
