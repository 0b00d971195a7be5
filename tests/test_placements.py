"""Objects nobody placed for the arm (issue 16): the divergent placement, and a short placement study."""

from __future__ import annotations

import numpy as np
import pytest

from octocosim.run.scenario_run import simulate
from octocosim.studies.placements import (
    format_placement_table,
    placement_runs,
    placement_table,
    random_placements,
    run_placements,
)

from reference import SCENARIOS

#: The square at heading 0.243 rad, its nearest corner 6 mm off the straight 4-link arm, 0.12 m out,
#: where the paper's inverse convex hull diverged (84.8 ... 151.7 %).
DIVERGENT = [0.15992, 0.09162, 0.24315]


@pytest.fixture(scope="module")
def divergent_fixed():
    return simulate(SCENARIOS / "square_4link.yaml", {"object_pose": DIVERGENT, "hull.method": "evidence"})


@pytest.fixture(scope="module")
def divergent_planned():
    return simulate(SCENARIOS / "square_4link.yaml", {"object_pose": DIVERGENT, "hull.method": "evidence",
                                                      "sequence.planner": "planned", "sequence.positions": 4,
                                                      "sequence.attempts_per_position": 2})


@pytest.mark.xdist_group("divergent")
def test_the_divergent_placement_improves_at_the_second_position_on_the_fixed_schedule(divergent_fixed):
    r = divergent_fixed
    assert r.status == "completed"
    errors = r.area_errors
    first_position = [e for e, a in zip(errors, r.attempts) if a["position"] == 1]
    second_position = [e for e, a in zip(errors, r.attempts) if a["position"] == 2]
    assert second_position[0] < first_position[-1]          # it falls when the base moves
    assert errors[-1] < 25.0
    ich = [m["area_error_ich_initial"] for m in r.models]
    assert ich[-1] > 100.0 and errors[-1] < ich[-1] / 4      # the paper's model of the same run diverges


@pytest.mark.xdist_group("divergent")
def test_the_divergent_placement_ends_below_10_percent_with_the_planner(divergent_planned):
    r = divergent_planned
    assert r.status == "completed"
    assert r.area_errors[-1] < 10.0
    assert len(r.plans) >= 1                                  # the positions after the first were planned
    steps = np.diff(r.area_errors)
    assert steps.max() <= 1.0                                 # never more than a point worse for an attempt


def test_random_placements_lie_beside_the_arm_and_clear_of_it():
    from shapely.geometry import LineString

    from octocosim.files.object_file import load_object

    from reference import MODELS

    for name in ("square_200g.yaml", "triangle.yaml", "pentagon.yaml", "circle.yaml", "cuboid.yaml"):
        spec = load_object(MODELS / name)
        for pose in random_placements(spec.polygon, 0.4, 0.025, 20, seed=5):
            poly = spec.polygon(pose)
            gap = LineString([(0, 0), (0.4, 0)]).distance(poly) - 0.025
            assert 0.003 - 1e-9 <= gap <= 0.02 + 1e-9
            assert poly.bounds[1] > 0            # on the counter-clockwise side
            low = np.asarray(poly.exterior.coords)[np.argmin(np.asarray(poly.exterior.coords)[:, 1])]
            assert 0.1 - 1e-9 <= low[0] <= 0.3 + 1e-9   # along the middle half of the arm


@pytest.mark.xdist_group("placements")
def test_a_short_placement_study_beats_the_inverse_convex_hull(tmp_path):
    """One placement each of the square and the triangle (seed 2027, not used in tuning), 4-link arm.

    The direction of the goal: on the same runs, the evidence model with the
    planner ends below the inverse convex hull and below the evidence model
    on the paper's fixed schedule; no run fails, keeps a false contact or
    pushes the object 16 mm.
    """
    runs = placement_runs(4, ["square", "triangle"], 1, seed=2027)
    rows = run_placements(runs, tmp_path, workers=1, progress=False)
    table = placement_table(rows)
    assert "evidence+planned" in format_placement_table(table)
    by = {(t["object"], t["method"]): t for t in table}
    for obj in ("square", "triangle"):
        planned = by[(obj, "evidence+planned")]["area_error"]["median"]
        assert planned < by[(obj, "ich+fixed")]["area_error"]["median"]
        assert planned < by[(obj, "evidence+fixed")]["area_error"]["median"]
        # the same runs scored by the model held to the kept contacts' hull: reported, not ranked
        # (neither bound is the better estimate on every run: the README's table)
        for method in ("tight+planned", "tight+fixed"):
            assert by[(obj, method)]["area_error"]["n"] == 1
            assert 0.0 < by[(obj, method)]["area_error"]["median"] < 200.0
    from octocosim.results.placement_figures import plot_placements

    assert plot_placements(rows, tmp_path / "placements.png").read_bytes()[:4] == b"\x89PNG"
    # each run's directory holds the tight model beside the model: scored as the summary says,
    # and clear of the free space that the run's evidence.geojson records
    import json

    import shapely
    from shapely.geometry import shape

    from octocosim.grasp.metrics import area_error
    from octocosim.results.reader import load_results

    for row in rows:
        d = tmp_path / "runs" / row["run"]
        res = load_results(d)
        assert res.tight_models[-1][0] == res.reconstructions[-1][0]
        last = res.tight_models[-1][1]
        assert area_error(last, res.truth) == pytest.approx(row["summary"]["area_error_tight_after_attempt"][-1])
        free = shapely.union_all([shape(f["geometry"]) for f in json.loads((d / "evidence.geojson").read_text())["features"]
                                  if f["properties"]["kind"] == "free space"])
        assert last.intersection(free).area <= 1e-9 * last.area
        # every localisation made while the object touched the arm is scored against the nearest
        # true contact, those put on a link that did not touch among them
        contacts = [f["properties"] for f in json.loads((d / "evidence.geojson").read_text())["features"]
                    if f["properties"]["kind"] == "contact" and f["properties"]["true_links"]]
        for c in contacts:
            assert c["nearest_true_contact_m"] is not None
            if c["link"] in c["true_links"]:
                assert c["nearest_true_contact_m"] <= c["localisation_error_m"] + 1e-12
            else:
                assert c["localisation_error_m"] is None
        ev = row["summary"]["evidence"]
        assert ev["nearest_true_contact_m"]["checked"] == len(contacts)
        assert 0.0 < ev["boundary_touched"] <= 1.0
        assert ev["wrong_link"] == sum(c["link"] not in c["true_links"] for c in contacts)
        for method in ("evidence+fixed", "evidence+planned"):
            assert by[(obj, method)]["not_completed"] == 0
            assert by[(obj, method)]["false_contacts_kept"] == 0
            assert by[(obj, method)]["displacement_mm"]["worst"] < 16.0


def _row(schedule, errors, tight, ich, k, final=None):
    return {"arm": 4, "object": "square", "placement": k, "schedule": schedule, "object_pose": [0.2, 0.1, 0.0],
            "run": f"r{k}", "status": "completed",
            "summary": {"status": "completed", "area_error": errors[-1], "iou": 0.9, "object_displacement_max_m": 0.002,
                        "area_error_after_attempt": errors, "area_error_tight_after_attempt": tight,
                        "area_error_ich_after_attempt": ich, "detection": {"precision": 1.0, "recall": 1.0},
                        "area_error_vs_final_pose": final}}


@pytest.mark.parametrize("method, runs, largest", [
    ("evidence+planned", 1, 1.5),     # 50 40 41.5 30 rises by 1.5; 9 8 8.5 by 0.5
    ("tight+planned", 2, 20.0),       # 60 62 rises by 2; 30 10 30 by 20
    ("evidence+fixed", 0, -2.0),      # only falls
    ("ich+fixed", 1, 100.0),          # 80 70 170: the paper's hull diverging
])
def test_the_table_counts_the_runs_whose_error_rose_more_than_a_point(method, runs, largest):
    rows = [_row("planned", [50.0, 40.0, 41.5, 30.0], [60.0, 62.0], None, 0),
            _row("planned", [9.0, 8.0, 8.5], [30.0, 10.0, 30.0], None, 1),
            _row("fixed", [30.0, 28.0, 26.0], [20.0, 10.0], [80.0, 70.0, 170.0], 2)]
    by = {t["method"]: t for t in placement_table(rows)}
    assert by[method]["rises"]["runs"] == runs
    assert by[method]["rises"]["largest"] == pytest.approx(largest)
    assert "rose >1 pt" in format_placement_table(list(by.values()))


def test_the_table_scores_the_evidence_model_against_the_object_where_the_run_left_it_too():
    # A pushed object: the model fits where the object ended better than where it began.
    rows = [_row("planned", [20.0, 12.0], [15.0, 9.0], None, 0, final=4.0),
            _row("planned", [30.0, 10.0], [15.0, 9.0], None, 1, final=6.0),
            _row("fixed", [30.0, 14.0], [20.0, 10.0], [80.0, 70.0], 2, final=8.0)]
    by = {t["method"]: t for t in placement_table(rows)}
    assert by["evidence+planned"]["area_error_final_pose"]["median"] == pytest.approx(5.0)
    assert by["evidence+planned"]["area_error_final_pose"]["worst"] == pytest.approx(6.0)
    assert by["evidence+fixed"]["area_error_final_pose"]["median"] == pytest.approx(8.0)
    assert by["tight+planned"]["area_error_final_pose"]["n"] == by["ich+fixed"]["area_error_final_pose"]["n"] == 0
    text = format_placement_table(list(by.values())).splitlines()
    assert "at final pose" in text[0]
    line = next(x for x in text if "evidence+planned" in x)
    assert "5.0/     6.0" in line
