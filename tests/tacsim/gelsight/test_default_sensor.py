"""One resolved sensor per run (issue 34, "the house", requirement 1): every entry point that is given no
sensor builds the default one, the shipped YAML (calibrated optics), and not the analytic dataclass default.

Compared by `sensor_model_id` (every field plus the calibration's source). Fast: configs, plans and
stubbed env constructors; one real env (touch at quarter size, cameras off).
"""

import dataclasses

import pytest

from tacsim.gelsight.config import (
    DEFAULT_CONFIG_PATH, SensorConfig, load_sensor_config, resolve_sensor_config, sensor_model_id,
)

DEFAULT_ID = sensor_model_id(load_sensor_config(DEFAULT_CONFIG_PATH))


def _analytic(cfg: SensorConfig) -> SensorConfig:
    return cfg.replace(optics=dataclasses.replace(cfg.optics, calibration=None))


class RecordingEnv:
    """Stands in for tasks.env.TacsimEnv: keeps the nominal sensor the real env would resolve."""

    built: list = []

    def __init__(self, task, config=None, render_mode=None, *, sensor_config=None, **task_kwargs):
        from tasks.env import env_sensor_config
        self.config = config
        RecordingEnv.built.append(env_sensor_config(config, sensor_config))

    def close(self):
        pass


@pytest.fixture
def recording_env(monkeypatch):
    import tasks.env
    RecordingEnv.built = []
    monkeypatch.setattr(tasks.env, "TacsimEnv", RecordingEnv)
    return RecordingEnv.built


def test_the_resolver_gives_the_shipped_yaml_once():
    cfg = resolve_sensor_config()
    assert sensor_model_id(cfg) == DEFAULT_ID and cfg.optics.calibration == "taxim:gelsight_mini"
    assert resolve_sensor_config(None) is cfg and resolve_sensor_config(str(DEFAULT_CONFIG_PATH)) is cfg
    assert resolve_sensor_config(cfg) is cfg
    assert sensor_model_id() == DEFAULT_ID


def test_the_dataclass_default_is_the_analytic_variant_of_the_shipped_yaml(tmp_path):
    """SensorConfig() stays analytic (the optics' own tests build it), and equals the shipped YAML in every other
    field: the YAML's numbers and the dataclass's cannot drift apart."""
    assert SensorConfig() == _analytic(resolve_sensor_config())
    assert sensor_model_id(SensorConfig()) != DEFAULT_ID
    other = tmp_path / "analytic.yaml"
    SensorConfig().save_yaml(other)
    assert resolve_sensor_config(other) == SensorConfig()


def test_press_api_and_demo_use_the_default():
    from tacsim.cli.demo import demo_configs
    from tacsim.press import PressConfig
    assert sensor_model_id(PressConfig().sensor) == DEFAULT_ID
    assert {sensor_model_id(cfg.sensor) for _, cfg in demo_configs()} == {DEFAULT_ID}
    assert PressConfig(sensor=SensorConfig()).sensor == SensorConfig()  # an explicit sensor is kept


def test_press_cli_uses_the_default(monkeypatch, tmp_path):
    import tacsim.press
    from tacsim.cli.main import build_parser

    class Pressed(Exception):
        pass

    seen = []

    def fake_press(cfg):
        seen.append(cfg)
        raise Pressed

    monkeypatch.setattr(tacsim.press, "run_press", fake_press)
    args = build_parser().parse_args(["press", "--depth-mm", "1", "--out", str(tmp_path / "p")])
    with pytest.raises(Pressed):
        args.func(args)
    assert sensor_model_id(seen[0].sensor) == DEFAULT_ID


def test_an_env_uses_the_default():
    from tacsim.gelsight.config import scaled_sensor_config
    from tasks.env import EnvConfig, TacsimEnv
    env = TacsimEnv("PegInHole", EnvConfig(cameras=False, tactile=True, tactile_scale=0.25))
    try:
        assert sensor_model_id(env.nominal_sensor_config) == DEFAULT_ID
        assert env.sensor_config == scaled_sensor_config(resolve_sensor_config(), 0.25)
        assert env.robot.sensor.config == env.sensor_config
    finally:
        env.close()


def test_the_factory_env_and_records_use_the_default(recording_env, tmp_path):
    from randomization import factory
    cfg = factory.GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(tmp_path / "d"))
    assert cfg.sensor is None and sensor_model_id(cfg.sensor_config()) == DEFAULT_ID
    assert cfg.sensor_config() is cfg.sensor_config()  # loaded once, handed out
    factory.make_env(cfg, "tacsim/PegInHole-v0")
    assert [sensor_model_id(s) for s in recording_env] == [DEFAULT_ID]
    assert factory.shard_versions(cfg.sensor_config())["sensor_model"] == DEFAULT_ID


def test_the_factory_passes_its_sensor_object_to_the_env(recording_env, tmp_path):
    from randomization import factory
    other = tmp_path / "analytic.yaml"
    SensorConfig().save_yaml(other)
    cfg = factory.GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(tmp_path / "d"), sensor=str(other))
    factory.make_env(cfg, "tacsim/PegInHole-v0")
    assert recording_env == [SensorConfig()] and recording_env[0] is cfg.sensor_config()


def test_the_eval_env_uses_the_default(recording_env, monkeypatch):
    from collections import OrderedDict

    from policy.eval import EvalConfig, runner
    from randomization.suites import Suite
    monkeypatch.setitem(runner._WORKER, "envs", OrderedDict())  # no env another test kept
    plan, _ = runner.plan_eval(EvalConfig(policy="expert", tasks=("PegInHole",), episodes=1, out="unused"))
    assert plan["sensor"]["yaml"] is None and plan["sensor"]["id"] == DEFAULT_ID
    assert "sensor" not in plan["identity"] and "sensor_model" not in plan["identity"]  # older folders resume
    runner._worker_env("tacsim/PegInHole-v0", plan["requirements"], False, Suite.from_dict(plan["suite"]), 1.0,
                       plan["sensor"])
    assert [sensor_model_id(s) for s in recording_env] == [DEFAULT_ID]
    assert recording_env[0] == resolve_sensor_config()
