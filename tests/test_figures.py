"""The paper's figures are reproduced by commands and show what the paper reports."""

from __future__ import annotations

import json

from marine_cas_env.cli import main


def test_fig6_tracking_figure(tmp_path) -> None:
    assert main(["figure", "fig6", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fig6_tracking.png").stat().st_size > 50_000
    errors = json.loads((tmp_path / "fig6_tracking.json").read_text())
    # The IMM in the env (7 models, default parameters, sigma = 2 m fixes) follows the
    # paper's target: v = 1.5723 m/s, omega = 0.0312 rad/s.
    assert errors["after_60s"]["speed_rmse_mps"] < 0.1
    assert errors["after_60s"]["turn_rate_rmse_radps"] < 0.02
    assert errors["after_60s"]["position_error_mean_m"] < 2.0


def test_unknown_figure(capsys) -> None:
    assert main(["figure", "fig99", "--out", "/tmp/unused"]) == 2
    assert "unknown figure 'fig99'; valid:" in capsys.readouterr().err


def test_fig5_fig6_prediction_and_fig7(tmp_path) -> None:
    for name, files in (
        ("fig5", ["fig5_potential_field.png"]),
        ("fig6_prediction", ["fig6_prediction.png", "fig6_cas_run.png"]),
        ("fig7", ["fig7_bottleneck.png", "fig7_formation_error.png"]),
    ):
        assert main(["figure", name, "--out", str(tmp_path)]) == 0
        for f in files:
            assert (tmp_path / f).stat().st_size > 30_000, f


def test_fig6_prediction_legend_names_each_element_once() -> None:
    from marine_cas_env.figures.cas_figures import prediction_figure

    fig = prediction_figure(0)
    _, labels = fig.axes[0].get_legend_handles_labels()
    assert len(labels) == len(set(labels)), labels
    assert sum("static virtual obstacle" in lab for lab in labels) == 1, labels
    # paper_fig6's re-plan is a give-way crossing: the COLREG barrier is drawn, marked as ours
    barrier = [lab for lab in labels if "COLREG" in lab]
    assert barrier == ["COLREG port-side barrier (beyond the paper)"], labels
