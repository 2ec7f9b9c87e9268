"""Grasp generation judged in physics: coverage of the graspable objects over many scenes.

The denominator comes from an exhaustive oracle on the true outlines (``truth.graspable_objects``):
an object boxed in by its neighbours is not graspable by any method, so it does not count.
"""

from __future__ import annotations

import numpy as np
from conftest import generated

import mjassist as mja
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.generate import generate_grasps
from mjassist.scene.truth import graspable_objects

SEEDS = range(20)


def test_kde_grasps_cover_the_graspable_objects_of_five_object_scenes() -> None:
    model = ContactModel.from_demo("pinch")
    graspable_total, covered_total, top_verified = 0, 0, []
    for seed in SEEDS:
        scene = generated(seed, 5)
        graspable = graspable_objects(scene)
        grasps = generate_grasps(scene, mja.scan(scene), model, seed=seed, verify=True)
        held = {c.verification.object_id for c in grasps if c.verification and c.verification.ok}
        # A verified grasp holds a real object, and the label agrees with what physics held.
        assert held <= graspable | {c.object_id for c in grasps}
        for c in grasps:
            if c.verification is not None and c.verification.ok:
                assert c.verification.object_id == c.object_id
                assert c.verification.lift_m > 0.04
        graspable_total += len(graspable)
        covered_total += len(held & graspable)
        top_verified += [bool(c.verification and c.verification.ok) for c in grasps.candidates[:10]]
    assert graspable_total >= 30  # the scenes leave enough to grasp for the figure to mean something
    assert covered_total / graspable_total >= 0.8, (covered_total, graspable_total)
    assert np.mean(top_verified) >= 0.85
