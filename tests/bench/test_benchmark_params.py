"""What the harness passes to the learner per algorithm, and what it records of it: the
`sac_overrides` and `beta` columns (issue 16), so an ablation's rows never pass for the default's."""

from __future__ import annotations

from pathlib import Path

import pytest
from learning_benchmark import Settings, algo_parameters, recorded_beta, sac_overrides


def settings(*parameters: tuple[str, str], beta: float = 100.0) -> Settings:
    here = Path(".")
    return Settings(
        task="point_mass-easy",
        steps=1000,
        beta=beta,
        batch_size=256,
        eval_interval=500,
        eval_episodes=2,
        threads=1,
        learner=here,
        first_domain=60,
        stall_s=180.0,
        extra_parameters=parameters,
        runs=here,
        results=here,
        expert_bag=here,
        expert_mapping=here,
    )


def test_each_algorithm_is_its_learner_parameters():
    assert algo_parameters("sac_eo", 100.0) == {}
    assert algo_parameters("sac_eo_paper", 50.0) == {
        "sac.rule": "paper",
        "sac.beta": "50.0",
    }
    assert algo_parameters("bco", 100.0) == {"sac.rule": "paper", "sac.beta": "0.0"}
    assert algo_parameters("sac", 100.0) == {"sac.expert_weighting": "sac"}
    assert algo_parameters("fixed_eps_0.1", 100.0)["sac.fixed_eps"] == "0.1"
    with pytest.raises(SystemExit, match="unknown algo 'sac_eo_beta'"):
        algo_parameters("sac_eo_beta", 100.0)
    with pytest.raises(SystemExit, match="not in"):
        algo_parameters("fixed_eps_2", 100.0)


def test_overrides_are_the_sac_parameters_beyond_the_algorithms_own_sorted():
    plain = settings(("sac.seed", "3"), ("sac.threads", "1"), ("sac.batch_size", "256"))
    assert sac_overrides(plain, "sac_eo") == ""
    ablation = settings(
        ("sac.model_batches", "shared"),
        ("sac.beta", "0.5"),
        (
            "expert_topic",
            "/x",
        ),  # not a sac.* parameter: not configuration of the engine
    )
    assert sac_overrides(ablation, "sac_eo") == "sac.beta=0.5 sac.model_batches=shared"
    # The paper rule's own parameters are its algorithm, not overrides of it.
    paper = settings(("sac.rule", "paper"), ("sac.expert_error_units", "delta_std"))
    assert sac_overrides(paper, "sac_eo_paper") == "sac.expert_error_units=delta_std"
    # The same parameter with another value than the algorithm's own is an override.
    assert sac_overrides(settings(("sac.rule", "paper")), "sac_eo") == "sac.rule=paper"


def test_beta_is_recorded_where_the_run_set_it():
    assert recorded_beta(settings(), "sac_eo") == ""
    assert recorded_beta(settings(("sac.beta", "0.5")), "sac_eo") == "0.5"
    assert recorded_beta(settings(beta=50.0), "sac_eo_paper") == "50.0"
    assert recorded_beta(settings(), "sac") == ""
