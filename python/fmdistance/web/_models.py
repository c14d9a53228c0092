"""The JSON shapes of the API (pydantic models: they document ``/api/openapi.json``)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

Scalar = str | int | float | bool | None
#: The one definition of a take's duration (the CLI's ``info``, the pages and the API all use it).
DURATION = "seconds from the first frame to the last: (n_frames - 1) / fps"


class TakeRow(BaseModel):
    """One library entry as the Library page lists it."""

    id: str = Field(description="entry id: 12 hex digits (a hash of the entry's path)")
    name: str | None
    label: str | None = None
    format: str | None = None
    status: str = Field(description="'ok' or 'failed'")
    error: str | None = Field(None, description="why the file could not be indexed")
    error_kind: str | None = None
    skeleton: str | None = Field(None, description="skeleton signature")
    n_channels: int | None = None
    fps: float | None = None
    fps_source: str | None = None
    n_frames: int | None = Field(None, description="frames in the file (all of them, as the player plays them)")
    duration: float | None = Field(None, description=DURATION)
    profiled_frames: int | None = Field(None, description="frames the energy profile covers (n_frames - skip_frames)")
    up_axis: str | None = None
    skip_frames: int | None = Field(None, description="leading frames left out of the profile (bind pose)")
    path: str | None = Field(None, description="relative to the library's folder when under it")
    metadata: dict[str, Scalar] = Field(
        default_factory=dict,
        description="the library's other columns, one key per column (metadata_columns): the label CSV's "
        "(style, actor, session...; numbers where every value is one), then the library's own",
    )
    warnings: list[str] = Field(default_factory=list)


class TakeList(BaseModel):
    count: int
    ok: int
    failed: int
    labels: dict[str, int] = Field(description="entries per label ('' for unlabelled)")
    metadata_columns: list[str] = Field(description="the keys of each take's metadata, in order")
    csv_columns: list[str] = Field(default_factory=list, description="those that came from the label CSV")
    takes: list[TakeRow]


class SkeletonGroup(BaseModel):
    skeleton: str
    n_joints: int
    n_channels: int
    entries: int
    example: str | None = None


class LibraryInfo(BaseModel):
    name: str = Field(description="file name of the library")
    entries: int
    ok: int
    failed: int
    labels: int
    skeletons: list[SkeletonGroup]
    metadata_columns: list[str]
    csv_columns: list[str] = Field(default_factory=list, description="metadata columns from the label CSV")
    colour_columns: list[str] = Field(description="columns the map can colour by")
    feature_sets: list[str]
    default_feature_set: str
    map_feature_set: str
    report: str = Field(description="status of the report: none, building, ready, stale or failed")
    max_upload_bytes: int
    version: str


class Channel(BaseModel):
    channel: str
    energy: float


class SkeletonInfo(BaseModel):
    signature: str
    n_joints: int
    n_channels: int
    angle_unit: str
    length_unit: str


class TakeDetail(TakeRow):
    skeleton_info: SkeletonInfo | None = None
    top_channels: list[Channel] = Field(default_factory=list, description="most energetic channels (Euler)")


class PosesOut(BaseModel):
    """World positions of every joint and end site at every frame, quantised to int16.

    ``xyz[f, p] = origin + q[f, p] * scale`` where ``q`` is ``data`` decoded from base64 as
    little-endian int16, shaped (n_frames, n_points, 3).
    """

    n_frames: int
    n_points: int
    n_joints: int = Field(description="the first n_joints points are joints, the rest end sites")
    names: list[str]
    parents: list[int] = Field(description="parent point of each point (-1: none); each other pair is a bone")
    fps: float
    up_axis: str
    skipped_frames: int = Field(description="leading frames the profile left out (bind pose)")
    bounds: list[list[float]]
    origin: list[float]
    scale: float
    encoding: Literal["int16-le-base64"]
    data: str
    sides: list[str] = Field(default_factory=list, description="left, right, centre or '' per point")


class ChannelCurve(BaseModel):
    name: str
    values: list[float]


class Spike(BaseModel):
    frame: int
    first: int
    last: int
    peak_frame: int
    energy: float
    z: float | None
    ratio: float | None
    channels: str


class EnergyOut(BaseModel):
    """Per-frame energy (Figure 8): row i is the velocity from frame frames[i] to the next (1-based)."""

    variant: str
    fps: float
    frames: list[int]
    total: list[float] = Field(description="sum over all channels")
    channels: list[ChannelCurve] = Field(description="the channels with the highest peaks")
    spikes: list[Spike]
    threshold: float
    skipped_frames: int
    unit: str


class SearchQuery(BaseModel):
    kind: Literal["entry", "upload"]
    id: str = Field(description="entry id, or upload id for /api/uploads/{id}/poses")
    name: str | None
    label: str | None = None
    format: str | None = None
    n_frames: int | None = None
    fps: float | None = None
    fps_source: str | None = None
    duration: float | None = Field(None, description=DURATION)
    skeleton: str | None = None
    warnings: list[str] = Field(default_factory=list)


class SearchHit(BaseModel):
    rank: int
    id: str
    name: str | None
    label: str | None
    distance: float
    format: str | None = None
    duration: float | None = Field(None, description=DURATION)
    fps: float | None = None
    start_s: float | None = Field(None, description="window hits (subsequence search): start of the window")
    end_s: float | None = None
    start_frame: int | None = None
    end_frame: int | None = None


class SearchResult(BaseModel):
    query: SearchQuery
    feature_set: str
    pca: int | None
    k: int
    note: str | None = Field(None, description="e.g. which skeleton group a per-channel set searched")
    mode: Literal["take", "window"] = Field("take", description="whole takes, or windows of takes")
    hits: list[SearchHit]


class MapPoint(BaseModel):
    id: str
    name: str
    x: float
    y: float
    z: float
    outlier: bool
    copy_group: int | None = None  # with copies=true: the take's group of copies (fmdistance duplicates)


class MapOut(BaseModel):
    feature_set: str
    pca: bool
    axes: list[str]
    outlier_feature_set: str
    notes: list[str] = Field(default_factory=list, description="what was left out, e.g. takes of rigs not humanoid")
    points: list[MapPoint]


class OutlierRow(BaseModel):
    id: str
    name: Any
    path: Any = Field(None, description="the source file (take names repeat across sources)")
    label: Any = None
    kth_distance: float | None
    distance_z: float | None
    total_energy: float | None
    log_energy: float | None
    energy_z: float | None
    glitch_score: float | None = Field(None, description="log(1 + severity) of frames whose pose jumps away and back")
    glitch_frames: int | None = None
    score: float | None
    rank: int
    distance_rank: int
    energy_rank: int
    glitch_rank: int | None = None
    reason: str


class ReportStatus(BaseModel):
    status: str = Field(description="none, building, ready, stale (the library changed since) or failed")
    error: str | None = None
    url: str | None = Field(None, description="the report page, when there is one")
    given: bool = Field(description="a report given with --report (not built by the server)")
    seconds: float | None = Field(None, description="how long the last build took")


class Problem(BaseModel):
    detail: str


class DuplicatePair(BaseModel):
    group: int
    kind: str
    a: str | None
    b: str | None
    name_a: str | None
    name_b: str | None
    path_a: str | None
    path_b: str | None
    frame_error: float | None
    offset_s: float | None
    mirrored: bool
    evidence: str


class DuplicatesOut(BaseModel):
    thresholds: dict[str, float | int | str | None]
    summary: str
    notes: list[str]
    groups: int
    pairs: list[DuplicatePair]
    members: dict[str, int]
