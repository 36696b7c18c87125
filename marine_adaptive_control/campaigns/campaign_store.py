"""A campaign's folder: its manifest, its batch parts and the merged table (resume bookkeeping).

Each finished batch is written at once to ``DIR/parts/batch-NNNNN.parquet`` (its parquet metadata names the
campaign's definition hash, seed and batch, :func:`part_metadata`) and then recorded in ``DIR/manifest.json``
(:func:`record_batch`), so an interrupted campaign resumes without redoing finished batches; on resume the
manifest, the stored definition and every finished part's footer are size-checked and checked against this
campaign (:func:`open_campaign`, :func:`read_part`): nothing of another campaign is merged. At the end the parts
are concatenated into ``DIR/runs.parquet`` in run order (:func:`collect`). Parquet (pyarrow) is imported only
where a part is read or written.
"""

from __future__ import annotations

import json
import math
import os
import stat

from ..runs.settings import SettingsError
from .campaign_draws import (
    MANIFEST_FILE,
    definition_hash,
    manifest_limit,
    read_bounded,
    read_definition,
    read_json_bounded,
    write_definition,
)

#: The manifest's file name in the campaign's folder.
MANIFEST = MANIFEST_FILE


#: Largest part file read for a batch of R runs: this plus ``PART_BYTES_PER_RUN * R`` (a row is ≈ 40 numeric
#: columns for the 1-DOF examples, ≈ 110 for bluerov2_heavy, under 2 kB uncompressed).
PART_BASE_BYTES, PART_BYTES_PER_RUN = 2**20, 64 * 2**10


#: Keys of a part's parquet metadata: the campaign (definition hash, seed) and the batch it holds.
PART_META = {"definition_hash": b"campaign.definition_hash", "seed": b"campaign.seed", "batch": b"campaign.batch"}


class CampaignError(Exception):
    """A campaign cannot start or continue; the message says why."""


def write_json(path, obj):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=float) + "\n")
    tmp.replace(path)


def _is_int(x):
    return isinstance(x, int) and not isinstance(x, bool)


def check_manifest(path, manifest, definition):
    """A :class:`CampaignError` (one line) unless ``manifest`` is a manifest of ``definition``'s campaign whose
    batch numbers are consistent: the folder of another campaign, or a damaged manifest, is refused.
    """
    if not isinstance(manifest, dict):
        raise CampaignError(f"{path}: damaged manifest (a JSON {type(manifest).__name__}); use a new --out")
    digest = definition_hash(definition)
    if manifest.get("definition_hash") != digest:
        raise CampaignError(f"{path.parent} holds a different campaign (definition "
                            f"{manifest.get('definition_hash')}, this one {digest}); use a new --out or remove the "
                            "folder")
    runs = definition["runs"]

    def damaged(what):
        return CampaignError(f"{path}: damaged manifest ({what}); use a new --out")

    for key in ("runs", "batch_size", "batches"):
        if not _is_int(manifest.get(key)):
            raise damaged(f"{key!r} missing or not an integer")
    if manifest["runs"] != runs:
        raise damaged(f"runs {manifest['runs']}, the definition's {runs}")
    if not 1 <= manifest["batch_size"] <= runs:
        raise damaged(f"batch_size {manifest['batch_size']} outside 1 to {runs}")
    if manifest["batches"] != math.ceil(runs / manifest["batch_size"]):
        raise damaged(f"batches {manifest['batches']}, but {runs} runs in batches of {manifest['batch_size']} "
                      f"make {math.ceil(runs / manifest['batch_size'])}")
    done = manifest.get("done")
    if not isinstance(done, list) or not all(_is_int(b) and 0 <= b < manifest["batches"] for b in done):
        raise damaged(f"'done' is not a list of batch numbers 0 to {manifest['batches'] - 1}")
    if len(set(done)) != len(done):
        raise damaged("a batch is listed twice in 'done'")


def open_campaign(out, definition, batch_size):
    """(manifest, finished batch numbers): a new manifest, or the folder's own when it holds this campaign.

    Resuming, the manifest and the stored definition are size-checked, read once and checked against this
    campaign (:func:`check_manifest`, the definition's hash), and so is every finished part's footer (its
    campaign, seed, batch and row count, :func:`read_part`): nothing of another campaign is merged.
    """
    path = out / MANIFEST
    if path.exists():
        try:
            manifest = read_json_bounded(path, manifest_limit(definition["runs"]), "campaign manifest")
        except SettingsError as exc:
            raise CampaignError(f"{exc}; use a new --out") from None
        check_manifest(path, manifest, definition)
        try:
            read_definition(out, manifest_hash=manifest["definition_hash"])
        except SettingsError as exc:
            raise CampaignError(str(exc)) from None
        if batch_size is not None and batch_size != manifest["batch_size"]:
            raise CampaignError(f"{out}: this campaign was started with --batch-size {manifest['batch_size']}; "
                                "resume it with the same size (or leave --batch-size out)")
        done = sorted(b for b in manifest["done"] if _part(out, b).is_file())
        for b in done:
            read_part(out, manifest, definition, b, footer_only=True)
        return manifest, done
    (out / "parts").mkdir(parents=True, exist_ok=True)
    write_definition(out, definition)
    manifest = {"definition_hash": definition_hash(definition), "runs": definition["runs"],
                "batch_size": batch_size, "batches": math.ceil(definition["runs"] / batch_size), "done": []}
    write_json(path, manifest)
    return manifest, []


def _part(out, b):
    return out / "parts" / f"batch-{b:05d}.parquet"


def batch_runs(manifest, b):
    lo = b * manifest["batch_size"]
    return list(range(lo, min(lo + manifest["batch_size"], manifest["runs"])))


def part_metadata(definition, b) -> dict:
    """The parquet metadata of batch ``b``'s part: the campaign's definition hash and seed, and ``b``."""
    return {PART_META["definition_hash"]: definition_hash(definition).encode(),
            PART_META["seed"]: str(definition["seed"]).encode(), PART_META["batch"]: str(b).encode()}


def write_part(out, b, cols, definition):
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {"run": pa.int64(), "seed": pa.int64(), "stable": pa.bool_(), "settings_hash": pa.string()}
    schema = pa.schema([(name, types.get(name, pa.float64())) for name in cols],   # nulls stay float64
                       metadata=part_metadata(definition, b))
    path = _part(out, b)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(pa.table(cols, schema=schema), tmp)
    tmp.replace(path)


def read_part(out, manifest, definition, b, footer_only=False):
    """Batch ``b``'s part, checked: a regular file no larger than its runs can take, a readable parquet file
    whose metadata names this campaign (definition hash and seed) and batch ``b``, with one row per run of the
    batch. Returns the table (None with ``footer_only``: only the footer is read). Anything else is a
    :class:`CampaignError` naming the file: remove it and its batch is run again on resume.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = _part(out, b)
    runs = batch_runs(manifest, b)
    limit = PART_BASE_BYTES + PART_BYTES_PER_RUN * len(runs)
    redo = "remove it (its batch is run again when the campaign is resumed)"
    try:
        if footer_only:    # stat-checked like the full read, then only the footer is read
            st = os.stat(path)
            if not stat.S_ISREG(st.st_mode):
                raise SettingsError("not a regular file")
            if st.st_size > limit:
                raise SettingsError(f"{st.st_size:,} bytes, more than a batch part of {len(runs)} runs can take "
                                    f"({limit:,} bytes)")
            data = None
        else:
            data = read_bounded(path, limit, "batch part")
        source = pa.BufferReader(data) if data is not None else str(path)
        meta = pq.read_metadata(source)
        tags = meta.schema.to_arrow_schema().metadata or {}
    except (OSError, SettingsError, pa.ArrowException) as exc:
        raise CampaignError(f"{path}: not a readable batch part ({str(exc).splitlines()[0]}); {redo}") from None
    if PART_META["definition_hash"] not in tags:
        raise CampaignError(f"{path}: written without the campaign's hash and seed (by an older version of this "
                            "package), so it cannot be checked; re-run the campaign in a new --out (or " + redo + ")")
    want = part_metadata(definition, b)
    got = {k: tags.get(v, b"").decode(errors="replace") for k, v in PART_META.items()}
    if tags.get(PART_META["definition_hash"]) != want[PART_META["definition_hash"]] or \
            tags.get(PART_META["seed"]) != want[PART_META["seed"]]:
        raise CampaignError(f"{path}: a part of another campaign (definition {got['definition_hash']}, seed "
                            f"{got['seed']}; this one {definition_hash(definition)}, seed {definition['seed']}); "
                            + redo)
    if tags.get(PART_META["batch"]) != want[PART_META["batch"]]:
        raise CampaignError(f"{path}: holds batch {got['batch']} of this campaign, not batch {b}; {redo}")
    if meta.num_rows != len(runs):
        raise CampaignError(f"{path}: {meta.num_rows} rows, batch {b} has {len(runs)} runs; {redo}")
    if footer_only:
        return None
    try:
        table = pq.read_table(pa.BufferReader(data))
    except (OSError, pa.ArrowException) as exc:
        raise CampaignError(f"{path}: not a readable batch part ({str(exc).splitlines()[0]}); {redo}") from None
    if "run" not in table.column_names or table.column("run").to_pylist() != runs:
        raise CampaignError(f"{path}: does not hold runs {runs[0]}–{runs[-1]} of batch {b}; {redo}")
    return table.replace_schema_metadata(None)


def record_batch(out, manifest, definition, b, result):
    """Write batch ``b``'s part and mark it done in the manifest (in that order: a part is never listed
    before it is complete).
    """
    write_part(out, b, result["columns"], definition)
    manifest["done"] = sorted(set(manifest["done"]) | {b})
    manifest.setdefault("batch_workers", {})[str(b)] = result["worker"]
    manifest.setdefault("batch_cpu_s", {})[str(b)] = result["cpu_s"]
    write_json(out / MANIFEST, manifest)


def collect(out, manifest, definition):
    """Concatenate the parts into ``runs.parquet`` (rows in run order), each read once and checked
    (:func:`read_part`); returns the columns.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.concat_tables([read_part(out, manifest, definition, b) for b in range(manifest["batches"])])
    table = table.sort_by("run")
    pq.write_table(table, out / "runs.parquet")
    return table.to_pydict()
