"""A study report says what it ran on: robot, chain, seeds, every controller's gains and
where they came from; an included fragment that replaces a table is named."""

from delta_pin.study import load_config, parse_config
from delta_pin.study.provenance import chain_text, gains_text, override_notes, robot_text


def test_the_chain_and_the_robot_are_stated(tmp_path):
    config = load_config("studies/realistic.toml")
    chain = chain_text(config)
    assert "13,107,200" in chain and "delay 1 samples" in chain and "20 N·m" in chain
    assert "300 Hz" in chain and "Noise variance 0 rad²" in chain
    assert robot_text(config) == "Robot: Table II of the paper."
    assert "ideal" in chain_text(load_config("studies/mismatch.toml"))


def test_a_tuned_gain_names_its_tuning_and_a_replaced_table_is_noted(tmp_path):
    (tmp_path / "tuned").mkdir()
    (tmp_path / "tuned" / "pd.toml").write_text(
        '[controllers.pd]\ntype = "pd"\nkp = 40.0\n[controllers.pd.tuned]\ntrials = 500\n'
        'seeds = [1, 2, 3]\nsampler_seed = 7\nerror_mm = 3.25\n'
        'source = "delta-pin tune --controller pd (s/pd)"\n')
    study = {"include": ["tuned/*.toml"],
             "study": {"name": "s", "duration": 0.3, "replicates": 1,
                       "controllers": ["pd", "pd_only"]},
             "controllers": {"pd": {"type": "pd", "kp": 10.0}},
             "sweep": [{"kind": "noise", "levels": [0.0]}]}
    config = parse_config(study, tmp_path / "s.toml")
    text = gains_text(config, "pd")
    assert "kp = 40" in text and "500 trials of 3 seeds, sampler seed 7" in text
    assert "3.250 mm" in text and "replacing the study's own table" in text
    assert override_notes(config) == [f"the included {config.overrides[0][1]} replaces the "
                                      "study file's own [controllers.pd] table"]
    assert "its hand rule (not tuned)" in gains_text(config, "pd_only")
