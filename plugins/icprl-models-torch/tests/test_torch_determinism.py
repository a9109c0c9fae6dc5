"""Same seed, same records, whatever the number of workers: the shipped network's answers do not depend on which
pairs share a pass, nor on the share of the cores a worker gets."""

import numpy as np
import pytest
import torch

from icprl_core.models import Observation
from icprl_core.plugins import registry
from icprl_core.testing import bench_records
from icprl_models_torch.model import row_expected_p
from icprl_models_torch.world_model import TorchWorldModel, bin_logits


class Asked:
    """What bin_logits reads of a decision: its env and observation."""

    def __init__(self, observation: Observation) -> None:
        self.env, self.observation = "phyre", observation


def scenes(count: int) -> list[Asked]:
    rng = np.random.default_rng(0)
    return [Asked(Observation(image=np.zeros((4, 4, 3), np.uint8),
                              annotated=(rng.random((64, 64, 3)) * 255 * (rng.random((64, 64, 3)) > 0.8)).astype(np.uint8),
                              text=f"scene {i}: a red ball at ({i}, {2 * i})")) for i in range(count)]


@pytest.mark.parametrize("threads", [1, 2])
def test_a_pair_s_logits_and_p_are_the_same_bits_in_any_batch(threads):
    model = TorchWorldModel(model="all", threads=threads, remember=0)
    asked = scenes(5)
    pairs = [(asked[i % 5], f"Cell: {i % 37}, Radius: {i % 8}") for i in range(300)]
    whole = bin_logits(model.net, pairs, model.device)
    at = 0
    for size in (1, 7, 2, 57, 3, 230):  # the sizes at which the network's kernels gave other bits
        part = bin_logits(model.net, pairs[at : at + size], model.device)
        assert torch.equal(part, whole[at : at + size]), size
        assert torch.equal(row_expected_p(part), row_expected_p(whole)[at : at + size]), size
        at += size
    assert at == len(pairs)


def test_the_world_model_computes_on_its_own_thread_count_unless_told_to_leave_it():
    asked = scenes(1)[0]
    for threads, expected in ((1, 1), (0, 2)):
        model = TorchWorldModel(model="all", threads=threads, remember=0)
        torch.set_num_threads(2)  # as the ray executor sets each batch's share
        model.logits([(asked, "Cell: 3, Radius: 2")])
        assert torch.get_num_threads() == expected
    with pytest.raises(ValueError, match="threads must be non-negative, got -1"):
        TorchWorldModel(model="all", threads=-1)


def bench(out, *extra: str) -> list[dict]:
    return bench_records(out, "--env", "phyre", "--policy", "torch", "--world-model", "torch", "--world-model-option",
                         "model=all", "--tasks", "6", "--attempts", "3", "--seed", "3", *extra)


@pytest.mark.skipif("phyre" not in registry().names("environments"), reason="needs icprl-envs-phyre installed")
def test_the_own_agent_s_records_are_the_same_on_one_or_two_workers(tmp_path):
    one = bench(tmp_path / "w1", "--workers", "1", "--batch-size", "8")
    two = bench(tmp_path / "w2", "--workers", "2", "--batch-size", "2")
    assert len(one) == 6 and all(r["error"] is None and r["strategy"] == "perturbation" for r in one)
    assert two == one  # the search's every p_succ and q included
