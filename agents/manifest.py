"""A shipped agent as one checked unit: ``manifest.json`` lists its files and the facts they share.

The manifest is written when the agent is shipped (:func:`write_manifest`) and checked when it is
loaded (:func:`check_agent`). It records each file of the folder, its role (model, normalizer,
metadata, curves) and its sha256, and the facts the files must agree on: algorithm, seed,
whether observations are normalized, the residual controller (or none), the observation
layout and the plant (for agents whose metadata records it: the earlier ones are the linear
plant's, and their manifests predate the fact). A missing file, a file swapped for another
agent's or another seed's, or a metadata.json that contradicts the manifest is refused with the
file named, rather than benchmarked as a broken agent.

metadata.json is checked by its facts, not by its bytes: its evaluation numbers may be
recomputed without re-shipping the agent.
"""

from __future__ import annotations

import json
from pathlib import Path

from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.checksums import sha256_file as sha256

MANIFEST = "manifest.json"
METADATA = "metadata.json"
MODEL = "model.zip"
NORMALIZER = "vecnormalize.pkl"
FORMAT = 1
#: File name -> its role in a shipped agent.
ROLES = {
    MODEL: "model",
    NORMALIZER: "normalizer",
    METADATA: "metadata",
    "eval_curve.csv": "curves",
    "train_curve.csv": "curves",
}
#: Files whose bytes are checked; metadata.json is checked through :func:`agent_facts`.
CHECKSUMMED = tuple(name for name in ROLES if name != METADATA)


def agent_facts(metadata, source: Path) -> dict:
    """The facts of ``metadata`` (read from ``source``) every file of the agent must agree on."""
    if not isinstance(metadata, dict):
        raise ValueError(f"{source} holds a JSON {type(metadata).__name__}, not an object")
    required = ("algo", "seed", "normalize", "residual", "observation_labels", "observation_shape")
    missing = [key for key in required if key not in metadata]
    if missing:
        raise ValueError(f"{source} lacks {missing}: it does not say how the agent was made")
    residual = metadata["residual"] or None
    plant = {"plant": metadata["plant"]} if "plant" in metadata else {}
    return {
        **plant,
        "algo": metadata["algo"],
        "seed": metadata["seed"],
        "normalize": metadata["normalize"] is not None,
        "residual": residual,
        "residual_scale": metadata.get("residual_scale") if residual else None,
        "observation_labels": list(metadata["observation_labels"]),
        "observation_shape": list(metadata["observation_shape"]),
    }


def read_json_object(path: Path) -> dict:
    """The JSON object in ``path`` (FileNotFoundError, or ValueError naming the file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing")
    try:
        content = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path} is not valid JSON: {e}") from e
    if not isinstance(content, dict):
        raise ValueError(f"{path} holds a JSON {type(content).__name__}, not an object")
    return content


def write_manifest(folder: Path) -> Path:
    """Write ``folder/manifest.json`` for the agent files in ``folder``; returns its path."""
    folder = Path(folder)
    metadata_path = folder / METADATA
    facts = agent_facts(read_json_object(metadata_path), metadata_path)
    if not (folder / MODEL).is_file():
        raise FileNotFoundError(f"{folder / MODEL} is missing: an agent needs its model")
    has_normalizer = (folder / NORMALIZER).is_file()
    if facts["normalize"] != has_normalizer:
        says = "normalizes" if facts["normalize"] else "does not normalize"
        raise ValueError(
            f"{metadata_path} says the agent {says} observations but {folder / NORMALIZER} "
            f"{'exists' if has_normalizer else 'is missing'}"
        )
    files = {METADATA: {"role": ROLES[METADATA]}}
    for name in CHECKSUMMED:
        if (folder / name).is_file():
            files[name] = {"role": ROLES[name], "sha256": sha256(folder / name)}
    manifest = {"format": FORMAT, "facts": facts, "files": dict(sorted(files.items()))}
    path = folder / MANIFEST
    atomic_write(path, (json.dumps(manifest, indent=2) + "\n").encode())
    return path


def check_agent(folder: Path) -> dict:
    """Check ``folder`` against its manifest; returns its metadata.

    FileNotFoundError names a missing file (the manifest included); ValueError names a file
    whose checksum differs from the manifest's, a file the manifest does not list, a
    metadata.json that is not an object or whose facts disagree with the manifest's.
    """
    folder = Path(folder)
    manifest_path = folder / MANIFEST
    if not manifest_path.is_file():
        raise FileNotFoundError(
            f"{manifest_path} is missing: a shipped agent is checked against its manifest "
            f"(write one for a checked agent with `python -m agents.ship --manifest-only {folder}`)"
        )
    manifest = read_json_object(manifest_path)
    if manifest.get("format") != FORMAT or not isinstance(manifest.get("files"), dict):
        raise ValueError(f"{manifest_path} is not a manifest of format {FORMAT}")
    files, recorded = manifest["files"], manifest.get("facts")
    for name in (MODEL, METADATA):
        if name not in files:
            raise ValueError(f"{manifest_path} does not list {name}, which every agent has")
    for name, entry in files.items():
        path = folder / name
        if not path.is_file():
            raise FileNotFoundError(
                f"{path} ({entry.get('role')}) is missing; {manifest_path} lists it"
            )
        digest = sha256(path) if "sha256" in entry else None
        if digest != entry.get("sha256"):
            raise ValueError(
                f"{path} ({entry.get('role')}) is not the file shipped with this agent: its sha256 "
                f"{digest[:12]}... differs from {manifest_path}'s {entry['sha256'][:12]}... "
                "(another agent's or another seed's file?)"
            )
    for name in CHECKSUMMED:
        if name not in files and (folder / name).exists():
            raise ValueError(
                f"{folder / name} ({ROLES[name]}) is not part of this agent: "
                f"{manifest_path} does not list it"
            )
    metadata_path = folder / METADATA
    metadata = read_json_object(metadata_path)
    facts = agent_facts(metadata, metadata_path)
    if facts != recorded:
        keys = recorded if isinstance(recorded, dict) else {}
        diff = "; ".join(
            f"{key}: {facts[key]!r} there, {keys.get(key)!r} in the manifest"
            for key in facts
            if facts[key] != keys.get(key)
        )
        raise ValueError(f"{metadata_path} disagrees with {manifest_path}: {diff}")
    if facts["normalize"] != (NORMALIZER in files):
        raise ValueError(
            f"{manifest_path} is inconsistent: normalize is {facts['normalize']} but it "
            f"{'does not list' if facts['normalize'] else 'lists'} {NORMALIZER}"
        )
    return metadata
