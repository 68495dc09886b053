"""ONNX export of a trained policy, for vehicle computers without a Python RL stack.

    auv3d export POLICY --onnx policy.onnx          (needs the extra: pip install auv3d[export])

The graph is built directly from the no-pickle policy files (`auv3d.policies.policy`) with
``onnx.helper``: the observation normalisation when the policy has one (Sub, Div, Clip),
Gemm + activation per hidden layer, Gemm to the action mean, Clip to the
action bounds — the deterministic actor, exactly what `Policy.predict(obs, deterministic=True)`
computes. Input ``observation`` (float32, [N, 78]), output ``action`` (float32, [N, 2]); the
metadata carries the observation layout (names in order), action names and bounds, spec
version and the training summary. A frame-stacking policy (v1 ``observation.frame_stack``)
takes the stack (`frame_stack` x one observation, names ``name@-L`` for the frame L decisions
back); the caller keeps the history, as `auv3d.envs.stacking.FrameStack` does.

Running it with onnxruntime alone::

    import numpy as np, onnxruntime as ort
    sess = ort.InferenceSession("policy.onnx")
    action = sess.run(["action"], {"observation": obs.astype(np.float32)[None]})[0][0]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from auv3d.policies.policy import Policy, load_policy

__all__ = ["export_onnx"]

_OPS = {"tanh": "Tanh", "relu": "Relu", "elu": "Elu"}
OPSET = 17


def export_onnx(policy: Policy | str | Path, out: str | Path) -> Path:
    """Write the deterministic actor of `policy` (a `Policy` or a policy path) as ONNX."""
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise ImportError(
            "ONNX export needs the 'onnx' package: pip install 'auv3d[export]'"
        ) from None
    if not isinstance(policy, Policy):
        policy = load_policy(policy)
    out = Path(out)
    if out.suffix != ".onnx":
        raise ValueError(f"{out}: the ONNX file name must end in .onnx")
    meta = policy.meta
    nodes, inits = [], []
    x = "observation"
    if policy.obs_mean is not None:  # VecNormalize statistics: (obs - mean) / std, clipped
        inits += [numpy_helper.from_array(policy.obs_mean, "obs_mean"),
                  numpy_helper.from_array(policy.obs_std, "obs_std"),
                  numpy_helper.from_array(np.float32(-policy.obs_clip), "obs_clip_lo"),
                  numpy_helper.from_array(np.float32(policy.obs_clip), "obs_clip_hi")]  # fmt: skip
        nodes += [helper.make_node("Sub", [x, "obs_mean"], ["obs_centred"]),
                  helper.make_node("Div", ["obs_centred", "obs_std"], ["obs_scaled"]),
                  helper.make_node("Clip", ["obs_scaled", "obs_clip_lo", "obs_clip_hi"],
                                   ["obs_normalized"])]  # fmt: skip
        x = "obs_normalized"
    for k, (W, b) in enumerate(policy.weights):
        inits += [numpy_helper.from_array(W.astype(np.float32), f"W{k}"),
                  numpy_helper.from_array(b.astype(np.float32), f"b{k}")]  # fmt: skip
        y = f"z{k}"
        nodes.append(helper.make_node("Gemm", [x, f"W{k}", f"b{k}"], [y], transB=1))
        if k < len(policy.weights) - 1:
            nodes.append(helper.make_node(_OPS[meta["activation"]], [y], [f"h{k}"]))
            y = f"h{k}"
        x = y
    inits += [numpy_helper.from_array(policy.action_low.astype(np.float32), "low"),
              numpy_helper.from_array(policy.action_high.astype(np.float32), "high")]  # fmt: skip
    # Clip with per-dimension bounds: Max then Min (Clip takes scalar bounds only)
    nodes += [helper.make_node("Max", [x, "low"], ["lo_clipped"]),
              helper.make_node("Min", ["lo_clipped", "high"], ["action"])]  # fmt: skip
    graph = helper.make_graph(
        nodes, "auv3d_actor",
        [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["N", policy.obs_dim])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", int(meta["act_dim"])])],
        inits,
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="auv3d")  # fmt: skip
    model.ir_version = 8  # readable by onnxruntime releases of the last years
    for key, value in {
        "format": "auv3d-policy-onnx",
        "obs_names": json.dumps(meta["obs_names"]),
        "obs_dim": str(policy.obs_dim),
        # v1 frame stacking: the input is `frame_stack` observations, oldest first, taken
        # `frame_stride` decisions apart (each slot the first observation at an episode's start)
        "frame_stack": str(policy.frames),
        "frame_stride": str(policy.stride),
        "action_names": json.dumps(meta.get("action_names", [])),
        "action_low": json.dumps(meta["action_low"]),
        "action_high": json.dumps(meta["action_high"]),
        "spec": meta.get("spec", ""),
        "env_id": meta.get("env_id", ""),
        "env_config": json.dumps(meta.get("env_config")),
        "training": json.dumps(meta.get("training", {})),
        "action_semantics": "rudder, elevator as fractions of the fin limit (30 deg)",
    }.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    onnx.save(model, tmp)
    tmp.replace(out)
    return out
