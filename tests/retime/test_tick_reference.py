"""The tracked reference of a retimed motion (track/simulate.py: tick_reference): q̈ and τ
fed forward at each tick are the retimed samples' own, and agree with the model's inverse
dynamics (τ = B⁻¹ ID(q, q̇, q̈))."""
from __future__ import annotations

import numpy as np

from workbench.retime import retime
from workbench.track.simulate import tick_reference

from support import two_link  # noqa: E402


def test_the_tracked_reference_of_a_retimed_motion_agrees_with_the_inverse_dynamics():
    p = two_link("toppra", gridpoints=100)
    model = p.build_model()
    rate = 1000.0
    r = retime(p, model=model, rate=rate)
    ref = tick_reference(p, r.trajectory, model, rate, None)
    K = ref.t.size
    tau_id = np.linalg.lstsq(np.asarray(model.B, float),
                             np.asarray(model.inverse_dynamics.map(K)(ref.q, ref.dq, ref.ddq)),
                             rcond=None)[0]
    scale = np.max(np.abs(ref.tau))
    assert np.max(np.abs(ref.tau - tau_id)) <= 1e-6 * scale
    # and q̈ is the retimed samples' own (their mean over the neighbouring samples)
    own = r.trajectory.sample(ref.t).ddq
    assert np.max(np.abs(ref.ddq - own)) <= 1e-9 * np.max(np.abs(own))
