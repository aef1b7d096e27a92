"""The paper's verbal choice rule of the lattice model (``rule: paper``) and the labels
of the model's extensions."""
from __future__ import annotations

import numpy as np
import pytest

from ped_sim_ros.core.lattice import LatticeModel
from ped_sim_ros.core.lattice_params import LatticeParams, extensions
from ped_sim_ros.core.lattice_stats import trail_statistics


def one_step_choices(p_random, V_ahead, trials=3000):
    """Where a walker heading east (view: NE, E, SE... the three forward sites) goes
    in one step from the middle, with the field set beforehand; counts per site."""
    counts = {}
    for seed in range(trials // 100):
        m = LatticeModel(LatticeParams(rule="paper", p_random=p_random, n_walkers=100,
                                       seed=seed, size=(20, 20), start="center"))
        m.heading[:] = 0                                   # all facing east
        s0 = int(m.site[0])
        for d, v in V_ahead.items():
            m.V[m.nbr[s0, d]] = v
        m.step(1)
        for s in m.site.tolist():
            counts[s] = counts.get(s, 0) + 1
        nb = {int(m.nbr[s0, d]): d for d in (5, 0, 1)}
    return {nb[s]: c for s, c in counts.items()}


def test_paper_rule_without_randomness_goes_to_the_strongest_marking():
    c = one_step_choices(0.0, {1: -3.0, 0: -1.0, 5: 0.0})       # NE most strongly marked
    assert c == {1: 3000}


def test_paper_rule_random_share():
    """p_random = 0.3: 30 % of the steps at random over the three sites (10 % each),
    the rest to the strongest (NE): expected shares 0.8 / 0.1 / 0.1. With 3000 steps
    the binomial sd of a share is <= 0.0073: we allow 4 sd (0.03)."""
    c = one_step_choices(0.3, {1: -3.0, 0: -1.0, 5: -0.5})
    n = sum(c.values())
    assert c[1] / n == pytest.approx(0.8, abs=0.03)
    assert c[0] / n == pytest.approx(0.1, abs=0.03)
    assert c[5] / n == pytest.approx(0.1, abs=0.03)


def test_paper_rule_with_nothing_marked_is_a_random_walk():
    c = one_step_choices(0.0, {})
    n = sum(c.values())
    for d in (5, 0, 1):
        assert c[d] / n == pytest.approx(1 / 3, abs=0.04)


def test_paper_rule_forms_trails_with_the_papers_linear_production():
    """Fig. 5 set-up (100 walkers, 5000 steps, 100 x 100, from the middle), the paper's
    rule and linear production (saturation 0): with p_random = 0.2 the markings
    concentrate on trails (top-5 % share 0.60 over 2 seeds, 11.5 trail segments; the
    no-feedback control 0.08): required >= 5x the control and >= 3 segments; with every
    step random (p_random = 1) the share is the control's within 25 % (measured 0.079).
    """
    def stats(**kw):
        return [trail_statistics(LatticeModel(LatticeParams(saturation=0.0, seed=s,
                                                            **kw)).run())
                for s in (0, 1)]
    ctrl = np.mean([s["top5_share"] for s in stats(feedback=False)])
    paper = stats(rule="paper", p_random=0.2)
    assert np.mean([s["top5_share"] for s in paper]) >= 5 * ctrl
    assert np.mean([s["n_segments"] for s in paper]) >= 3
    rand = np.mean([s["top5_share"] for s in stats(rule="paper", p_random=1.0)])
    assert rand <= 1.25 * ctrl


def test_extensions_are_named():
    assert len(extensions(LatticeParams())) == 3              # the bundled defaults
    assert extensions(LatticeParams(rule="paper", saturation=0.0,
                                    boundary="reflecting")) == []
    with pytest.raises(ValueError, match="rule: expected one of 'boltzmann', 'paper'"):
        LatticeParams(rule="greedy")
    with pytest.raises(ValueError, match="p_random: expected <= 1"):
        LatticeParams(p_random=1.5)


def test_check_names_the_extensions(tmp_path):
    from ped_sim_ros.scenario import load_scenario
    f = tmp_path / "n.yaml"
    f.write_text("model: active_walker\nlattice: {size: [20, 20], n_walkers: 5}\n")
    text = load_scenario(f).summary()
    assert "3 extension(s) of [HMS94]" in text and "periodic boundary" in text
    f.write_text("model: active_walker\nlattice: {size: [20, 20], n_walkers: 5, "
                 "rule: paper, saturation: 0, boundary: reflecting}\n")
    assert "only the paper's rules" in load_scenario(f).summary()
