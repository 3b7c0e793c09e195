"""The paper's torus experiment (Fig. torus): the 3D estimate, its hole, and the experiment module."""

from __future__ import annotations

import ergoprobe as ep


def test_torus_is_estimated_with_its_hole(torus_run):
    res, _ = torus_run
    m = res.metrics
    # the bar (0.75 with the grid SVM and barrier 500; 0.89 with the earlier libsvm estimator)
    assert m["volume_iou"] >= 0.6
    assert m["volume_error"] < 0.25
    (hole,) = m["torus_holes"]
    assert hole["hole_open"] and not hole["centre_solid"] and hole["P_centre"] < 0.1
    assert m["fraction_outside_domain"] == 0.0
    assert ep.load_scene("torus").sdf(res.arrays["x"][:, :3]).min() >= -1e-9
    # the estimate converges: much better at the end than after 10 s
    a = res.arrays
    assert a["snap_iou"][-1] > a["snap_iou"][a["snap_t"] <= 10.0][-1] + 0.1  # still improving after 10 s


def test_torus_experiment_writes_its_figures(tmp_path):
    from ergoprobe.experiments import torus

    res = torus.run({"out": tmp_path, "duration": 3.0})
    names = [f["path"] for f in res["files"]]
    assert names[0] == "fig_torus.png" and (tmp_path / "fig_torus.png").stat().st_size > 20_000
    if "fig_torus.html" in names:
        assert (tmp_path / "fig_torus.html").stat().st_size > 1_000_000
    assert (tmp_path / "runs" / "torus-0" / "metrics.json").exists()
    claims = [c if isinstance(c, dict) else c.to_dict() for c in res["claims"]]
    assert {c["op"] for c in claims} <= {"<=", ">="} and len(claims) == 2
    iou = next(c for c in claims if "R^3" in c["claim"])
    assert iou["value"] == res["numbers"]["volume_iou"]
    assert iou["holds"] == (iou["value"] >= torus.IOU_MIN)
