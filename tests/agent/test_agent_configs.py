"""The agent= config group composes into the schema, one file per variant."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from drive.agent import AgentConfig, ReinforceAgent, SACAgent, build_agent

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.mark.parametrize("name, variant, use_fixation", [
    ("sac_rae", "sac_rae", True), ("sac_mlp", "sac_mlp", True), ("sl", "sl", True),
    ("reinforce", "reinforce", True), ("no_fixation", "sac_rae", False),
])
def test_agent_group_files(name, variant, use_fixation):
    with initialize_config_dir(config_dir=str(CONFIGS / "agent"), version_base="1.3"):
        node = compose(name)
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(AgentConfig), node))
    assert cfg.variant == variant and cfg.use_fixation == use_fixation
    agent = build_agent(cfg, 128, [-1, -1, -1], [1, 1, 1])
    assert isinstance(agent, ReinforceAgent if variant == "reinforce" else SACAgent)


def test_default_yaml_states_the_schema_defaults():
    with initialize_config_dir(config_dir=str(CONFIGS / "agent"), version_base="1.3"):
        node = compose("sac_rae")
    assert OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(AgentConfig), node)) == AgentConfig()
