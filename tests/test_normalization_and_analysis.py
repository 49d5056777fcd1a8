import numpy as np
import pytest
from scipy.stats import rankdata

from bimanual.errors import InvalidInputError
from bimanual.grasp.analysis import (correlation_matrices, global_sensitivity_index, normalized_gsi,
                                     sensitivity_index, variation_deviation)
from bimanual.grasp.normalization import (TABLE_5_FAIR_GOOD, TABLE_7, Normalizer, PUBLISHED_STATISTICS, Statistics,
                                          grade, normalize)


def test_published_thresholds_are_table_7():
    percentiles = Normalizer.published()
    assert percentiles.thresholds["Q_A1"] == (0.0398, 0.9820)
    assert Normalizer.published("full_range").thresholds["Q_A2"] == (0.0, 735.5761)
    soft = Normalizer.published("soft_statistics").thresholds["Q_B1"]
    assert soft == pytest.approx((0.5808 - 0.2248, 0.5808 + 0.2248))
    with pytest.raises(InvalidInputError):
        Normalizer.published("median")


def test_table_5_boundaries_are_close_to_the_normalised_medians_of_table_7():
    """Our transcription check: Table 5's fair/good boundary is about the normalised median
    (the paper's own tables differ by up to 0.024, for Q_D1)."""
    for name, boundary in TABLE_5_FAIR_GOOD.items():
        stats = PUBLISHED_STATISTICS[name]
        assert normalize(stats.median, (stats.p10, stats.p90)) == pytest.approx(boundary, abs=0.025), name


def test_grades():
    assert [grade(v, 0.3) for v in (-0.1, 0.0, 0.29, 0.3, 1.0, 1.01)] == ["bad", "fair", "fair", "good", "good", "great"]
    grades = Normalizer.published().grades({"Q_A1": 0.0, "Q_A3": 0.5, "unknown": 1.0})
    assert grades == {"Q_A1": "bad", "Q_A3": "great"}


def test_thresholds_from_values_match_numpy():
    values = np.random.default_rng(0).gamma(2.0, 0.1, size=1000)
    stats = Statistics.of(values)
    assert stats.thresholds("percentiles") == (np.percentile(values, 10), np.percentile(values, 90))
    assert stats.thresholds("soft_statistics") == pytest.approx((values.mean() - values.std(ddof=1),
                                                                  values.mean() + values.std(ddof=1)))
    normalizer = Normalizer.from_values({"Q_X": values, "Q_constant": np.ones(10)})
    assert "Q_constant" not in normalizer.thresholds
    lower, upper = normalizer.thresholds["Q_X"]
    assert normalizer.fair_good["Q_X"] == pytest.approx((np.median(values) - lower) / (upper - lower))
    assert len(TABLE_7) == 10


def test_correlations_against_the_definitions():
    rng = np.random.default_rng(1)
    a = rng.normal(size=200)
    table = {"a": a, "b": 2 * a + rng.normal(size=200), "c": np.exp(a)}
    result = correlation_matrices(table)
    x, y = table["a"] - table["a"].mean(), table["b"] - table["b"].mean()
    assert result.pearson[0, 1] == pytest.approx(np.sum(x * y) / np.sqrt(np.sum(x * x) * np.sum(y * y)))
    ra, rc = rankdata(table["a"]), rankdata(table["c"])
    assert result.spearman[0, 2] == pytest.approx(np.corrcoef(ra, rc)[0, 1])
    assert result.spearman[0, 2] == pytest.approx(1.0)
    table["a"] = np.where(np.arange(200) == 5, np.nan, table["a"])
    assert correlation_matrices(table).samples == 199
    pair = correlation_matrices({"b": table["b"], "c": table["c"]})      # two metrics: still 2 x 2
    rb = rankdata(table["b"])
    assert pair.spearman.shape == (2, 2) and pair.spearman[0, 1] == pytest.approx(np.corrcoef(rb, rc)[0, 1])


def test_sensitivity_indices_by_hand():
    assert variation_deviation(1.0, [1.0, 3.0], "printed") == pytest.approx(np.sqrt(0 + 4) / 2)
    assert variation_deviation(1.0, [1.0, 3.0]) == pytest.approx(np.sqrt((0 + 4) / 2))
    # the root-mean-square form settles as variants are added, the printed one shrinks as 1/sqrt(n)
    rng = np.random.default_rng(0)
    spread = [variation_deviation(0.0, rng.normal(0.0, 0.3, n)) for n in (50, 5000)]
    printed = [variation_deviation(0.0, rng.normal(0.0, 0.3, n), "printed") for n in (50, 5000)]
    assert spread[1] == pytest.approx(0.3, rel=0.05) and spread[0] == pytest.approx(0.3, rel=0.3)
    assert printed[1] == pytest.approx(0.3 / np.sqrt(5000), rel=0.05)
    si = sensitivity_index([1.0, 0.0], [[1.0, 3.0], [0.5, -0.5, 0.0, 0.0]], "printed")
    assert si == pytest.approx((1.0 + np.sqrt(0.5) / 4) / 2)
    assert sensitivity_index([1.0, 0.0], [[1.0, 3.0], [0.5, -0.5, 0.0, 0.0]]) == \
        pytest.approx((np.sqrt(4 / 2) + np.sqrt(0.5 / 4)) / 2)
    gsi = global_sensitivity_index([si, 0.2])
    assert normalized_gsi(gsi, (0.1, 0.6)) == pytest.approx(100 * gsi / 0.5)
    with pytest.raises(ValueError, match="per reference grasp"):
        sensitivity_index([1.0], [])


def test_gsi_of_the_first_variations_is_a_run_of_that_many():
    """The paper's Fig. 9 set sizes come from one run of the largest: SI over the first n
    variations generated of each reference equals a separate study of n variations (the
    perturbations are drawn in the same order), and over all of them the study's own SI."""
    from conftest import panda_side_squeeze

    from bimanual.synthesis.sensitivity import sensitivity_study

    hand, target, _, grasp = panda_side_squeeze()
    assert grasp.force_closure
    body = target.collision_body()
    full = sensitivity_study(hand, target, body, [grasp], variations=12, seed=4)
    assert full.kept > 0 and full.si_of_first(12) == pytest.approx(full.si, nan_ok=True)
    short = sensitivity_study(hand, target, body, [grasp], variations=5, seed=4)
    assert 0 < short.kept < full.kept
    assert full.si_of_first(5) == pytest.approx(short.si, nan_ok=True) != full.si
    assert len(full.variants["Q_A2"][0]) == 12 and np.isnan(full.variants["Q_A2"][0]).sum() == 12 - full.kept


@pytest.mark.slow
def test_a_study_of_references_on_two_workers_is_the_one_in_this_process_and_resumes(tmp_path):
    """The reproduction's sensitivity study: two spawned workers give what this process gives
    (each reference draws its own perturbations); a rerun reads the stored study back (an
    object spec that cannot load proves nothing is closed again), its first n variants are a
    study of n, and a reference studied with fewer variants than asked is studied again."""
    import json
    import shutil

    from bimanual.db import GraspDatabase
    from bimanual.errors import BimanualError
    from bimanual.synthesis.approach import ApproachParameters
    from bimanual.synthesis.build import build_grasps
    from bimanual.synthesis.sensitivity import SensitivityResult, study_references

    db = tmp_path / "grasps.db"
    build_grasps("panda_gripper", "cookie_box", str(db), 2, seed=7, workers=1, batch=4)
    copy, fresh_db = (str(shutil.copy(db, tmp_path / name)) for name in ("copy.db", "fresh.db"))   # no study yet
    with GraspDatabase(db, create=False) as database:
        references = database.grasps()
    objects, approach = {"cookie_box": "cookie_box"}, ApproachParameters()
    pooled = study_references(str(db), references, objects, approach, 6, seed=7, workers=2)
    here = study_references(copy, references, objects, approach, 6, seed=7, workers=1)
    assert json.dumps(pooled, sort_keys=True) == json.dumps(here, sort_keys=True)
    assert all(len(study["variants"]) == 6 for study in pooled.values())
    kept = sum(v is not None for study in pooled.values() for v in study["variants"])
    assert 0 < kept < 12

    unloadable = {"cookie_box": "no_such_object"}
    again = study_references(str(db), references, unloadable, approach, 3, seed=7, workers=1)
    fresh = study_references(fresh_db, references, objects, approach, 3, seed=7, workers=1)
    assert json.dumps(again, sort_keys=True) == json.dumps(fresh, sort_keys=True)
    with pytest.raises(BimanualError):                   # 8 variants asked, 6 stored: closed again
        study_references(str(db), references, unloadable, approach, 8, seed=7, workers=1)

    study = SensitivityResult.of([s["reference"] for s in pooled.values()], [s["variants"] for s in pooled.values()])
    assert study.generated == 12 and study.kept == kept
    assert study.si_of_first(3) == pytest.approx(SensitivityResult.of(
        [s["reference"] for s in fresh.values()], [s["variants"] for s in fresh.values()]).si, nan_ok=True)
