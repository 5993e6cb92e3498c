"""From flown frames to the reconstruction that is scored, as an onboard pipeline would build it.

Each capture arrives with the pose the state estimate gives it (``sim/state_estimate``), not the true one.

1. *Labels* (``[reconstruction] labels``): ``camera`` takes the camera's per-pixel leaf label (a perfect
   segmenter, the paper's assumption); ``model`` labels each point by the nearest leaf point of the planner's
   model within ``label_tolerance`` (what a system with a prior scan has), -1 farther.
2. *Registration* (``registration = true``, not with exact poses): a pose graph over the frames (Open3D's
   ``global_optimization``) with one anchor node for the world.  Edges: every frame to the anchor, its
   estimated pose with the estimate's own uncertainty (motion capture: its sigma; VIO: its drift so far);
   consecutive frames under VIO, their estimated relative pose (drift over the leg between them); and
   point-to-plane ICP (Tukey loss) between the new frame and up to :data:`ICP_NEIGHBOURS` nearest earlier
   frames, kept only if the fit is good (fitness >= :data:`MIN_FITNESS`) and its correction lies within
   three standard deviations of the prior (the estimate's covariance) and the fit's own measured error
   (:data:`ICP_ERROR_T`): ungated ICP of a noisy frame to the reconstruction made motion-capture poses worse
   (FACTS.md), while a gate on the prior alone threw away most edges between noisy frames (EXPERIMENTS.md).  ICP edges are marked uncertain, so the optimiser's line
   process can still prune one.  The optimised poses place every frame; earlier frames move too.
3. *Reconstruction* (``method``): ``raw`` merges the registered points on 1 mm cells; ``fused`` averages each
   frame's points with the other frames' depths where they agree (the other frame's depth at the pixel the
   point projects to differs from the point's depth by less than ``fusion_agreement`` sigma of the sensor,
   weighted by 1 / sigma^2), then merges on 1 mm cells; ``tsdf`` integrates every frame into Open3D's tensor
   ``VoxelBlockGrid`` (``weight_threshold`` 0.5: FACTS.md) and extracts its points, each labelled as the
   nearest frame point.

Only leaf-labelled points join the reconstruction (what a segmented pipeline keeps).  Arrays are metres,
world ENU unless said; poses (4, 4) RDF camera to world.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.cells import point_cell_codes
from leafnbv.open3d_threads import one_thread
from leafnbv.sim.camera import DepthFrame, NoiseModel
from leafnbv.sim.plant.cloud import pack_label, unpack_label
from leafnbv.sim.state_estimate import EstimateModel, pose_error

RECON_VOXEL = 0.001
"""Metres: the reconstruction's points are merged on this grid."""
ICP_VOXEL = 0.003
"""Metres: frames are downsampled to this for registration."""
ICP_POINTS = 2000
"""At most this many points of a frame (seeded subset of the downsampled cloud) take part in ICP: the cost
of an ICP edge is linear in it."""
MIN_ICP_POINTS = 50
"""A frame with fewer points than this in the model's box takes part in no ICP edge."""
ICP_MARGIN = 0.03
"""Metres: frames are cropped to the planner's model's box grown by this before registration (the table
and the far background would dominate the fit and the cost)."""
ICP_NEIGHBOURS = 3
"""Earlier frames (nearest camera positions) each new frame is registered against."""
ICP_DISTANCE = 0.006
"""Metres: ICP's correspondence distance (a few sigma of the depth noise at 20 cm, 848 x 480)."""
MIN_FITNESS = 0.3
"""Fraction of the new frame's points with a correspondence for an ICP edge to be kept."""
GATE_SIGMAS = 3.0
"""An ICP edge whose correction exceeds this many standard deviations (the prior's and the fit's own error
together, plus the floor) is dropped."""
ICP_ERROR_T, ICP_ERROR_R = 0.0034, np.radians(0.68)
"""Metres, radians (3-D RMS): what an ICP fit between two noisy frames is off by at the camera.  MEASURED
(``benchmarks/mocap_ceiling.py --icp``, EXPERIMENTS.md issue 23): started at the exact relative pose of the flown
demo frames (plant A, B1, 848 x 480, every sensor error on), the 12 fits end 0.9-7.8 mm (RMS 3.4 mm) and
0.2-1.4 deg (RMS 0.68 deg) away, 0.4-3.1 mm at the frame's own points.  A gate on the prior alone dropped 4-9 of
12 edges whose correction was mostly the fit's own error, and with them what registration was worth: on the
same frames, VIO's aligned F1 at 2 mm was 0.698 / 0.726 (plants A / B) gated, 0.717 / 0.763 with every edge kept."""
FLOOR_T, FLOOR_R = 0.0005, np.radians(0.05)
"""Metres, radians: the least standard deviation an edge is given (keeps the information finite)."""


@dataclass
class _Frame:
    view: int
    frame: DepthFrame
    pc: np.ndarray
    """(K, 3) camera-frame points of the valid pixels."""
    ij: np.ndarray
    """(K, 2) their (row, col)."""
    labels: np.ndarray
    """(K,) int32 leaf label in the true cloud's dense leaf numbering (-1 not a leaf)."""
    ids: np.ndarray
    """(K,) int64 leaf instance id the planner is told (-1 not a leaf)."""
    estimated: np.ndarray
    true: np.ndarray
    distance: float
    """Metres flown at capture."""
    pose: np.ndarray
    """(4, 4) the registered pose (the estimated one until registration moves it)."""
    down: object = None
    """Open3D point cloud (camera frame, ICP_VOXEL, with normals) for registration."""


@dataclass
class FlownReconstruction:
    """The pipeline of the module doc, frame by frame.

    Args:
        method, labels, label_tolerance, registration, fusion_agreement, tsdf_voxel: ``[reconstruction]``.
        estimate: the estimator's figures (the registration's prior).
        noise: the sensor's noise model (fusion's agreement and weights), or None (noise-free).
        model_points, model_leaf_keys: the planner's model leaf points (M, 3) and each one's (class, instance).
        truth_leaf_keys: (L, 2) the true cloud's leaf keys (the camera's labels index them).
    """

    method: str
    labels: str
    label_tolerance: float
    registration: bool
    fusion_agreement: float
    tsdf_voxel: float
    estimate: EstimateModel
    noise: NoiseModel | None
    model_points: np.ndarray
    model_leaf_keys: np.ndarray
    truth_leaf_keys: np.ndarray
    frames: list = field(default_factory=list)
    seconds: dict = field(default_factory=lambda: {"labels": 0.0, "registration": 0.0, "fusion": 0.0})
    icp_edges: dict = field(default_factory=lambda: {"tried": 0, "low_fitness": 0, "outside_prior": 0, "kept": 0})
    """ICP edges between frames: fitted, dropped for a poor fit, dropped by the prior's gate, kept."""

    def __post_init__(self):
        self._model_tree = cKDTree(self.model_points) if len(self.model_points) else None
        key_to_truth = {(int(c), int(i)): k for k, (c, i) in enumerate(np.asarray(self.truth_leaf_keys))}
        keys = np.asarray(self.model_leaf_keys).reshape(-1, 2)
        self._model_ids = keys[:, 1].astype(np.int64)
        """(M,) each model point's leaf instance id."""
        # the distinct keys by one 1-D unique of the pairs packed into an int64 (a row-wise unique sorts rows
        # as opaque bytes: about 4x slower on the demo's model)
        packed = pack_label(keys[:, 0], keys[:, 1])
        uniq, inv = np.unique(packed, return_inverse=True)
        pairs = np.stack(unpack_label(uniq), axis=1)
        self._model_truth = np.array([key_to_truth.get((int(c), int(i)), -1) for c, i in pairs], np.int32)[
            np.asarray(inv, np.int64).ravel()]
        """(M,) each model point's leaf in the true cloud's numbering (-1: none there): worked out once, not
        per frame (a 848 x 480 frame's np.unique over its matched keys took about 60 ms)."""
        self._graph = None
        pts = self.model_points if len(self.model_points) else np.zeros((1, 3))
        self._box = (pts.min(0) - ICP_MARGIN, pts.max(0) + ICP_MARGIN)

    # ------------------------------------------------------------------ labels
    def _label(self, pts_world: np.ndarray, camera_leaf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.labels == "camera":
            keys = np.asarray(self.truth_leaf_keys)
            ids = np.where(camera_leaf >= 0, keys[np.maximum(camera_leaf, 0), 1] if len(keys) else -1, -1)
            return camera_leaf.astype(np.int32), ids.astype(np.int64)
        lab = np.full(len(pts_world), -1, np.int32)
        ids = np.full(len(pts_world), -1, np.int64)
        if self._model_tree is None or not len(pts_world):
            return lab, ids
        lo, hi = self._box
        near = np.flatnonzero(np.all((pts_world >= lo) & (pts_world <= hi), axis=1))  # skip the table and beyond
        d, j = self._model_tree.query(pts_world[near], k=1, distance_upper_bound=self.label_tolerance)
        ok = near[np.isfinite(d)]
        j = j[np.isfinite(d)]
        ids[ok] = self._model_ids[j]
        lab[ok] = self._model_truth[j]  # the model's leaf, named in the true cloud's numbering (per-leaf outputs)
        return lab, ids

    # ------------------------------------------------------------- one frame
    def add(self, view: int, frame: DepthFrame, estimated: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
        """Take one capture, placed at ``estimated`` after ``distance`` metres flown; returns its points (K, 3)
        world as registered now and their (K,) leaf instance ids for the planner (-1 not a leaf)."""
        pc, ij = frame.points_camera()
        camera_leaf = frame.leaf[ij[:, 0], ij[:, 1]]
        f = _Frame(view, frame, pc, ij, np.zeros(0, np.int32), np.zeros(0, np.int64), np.array(estimated, float),
                   np.array(frame.cam_to_world, float), float(distance), np.array(estimated, float))
        self.frames.append(f)
        if self.registration and self.estimate.kind != "truth":
            t = time.perf_counter()
            with one_thread():  # Open3D's reductions repeat their bits only on one thread
                self._register(f)
            self.seconds["registration"] += time.perf_counter() - t
        t = time.perf_counter()
        world = self.world_points(f)
        f.labels, f.ids = self._label(world, camera_leaf)
        self.seconds["labels"] += time.perf_counter() - t
        return world, f.ids

    @staticmethod
    def world_points(f: _Frame) -> np.ndarray:
        return f.pc @ f.pose[:3, :3].T + f.pose[:3, 3]

    # ------------------------------------------------------------ registration
    def _sigmas(self, distance: float) -> tuple[float, float]:
        return (max(FLOOR_T, self.estimate.position_sigma(distance)),
                max(FLOOR_R, np.radians(self.estimate.yaw_sigma_deg(distance))))

    def _info(self, st: float, sr: float, cam_to_world: np.ndarray) -> np.ndarray:
        """(6, 6) information (rotation first, Open3D's order) of a pose prior with position sigma ``st`` and
        heading sigma ``sr``, in the camera's frame (Open3D's edge residual is in the source node's frame).  VIO
        observes roll and pitch through gravity: they keep the floor sigma; mocap's attitude is isotropic."""
        rp = FLOOR_R if self.estimate.kind == "vio" else sr
        w = np.diag([1 / rp**2, 1 / rp**2, 1 / sr**2])
        r = np.asarray(cam_to_world)[:3, :3]
        out = np.zeros((6, 6))
        out[:3, :3] = r.T @ w @ r
        out[3:, 3:] = np.eye(3) / st**2
        return out

    def _register(self, f: _Frame) -> None:
        import open3d as o3d

        reg = o3d.pipelines.registration
        world = f.pc @ f.estimated[:3, :3].T + f.estimated[:3, 3]
        lo, hi = self._box
        near = np.all((world >= lo) & (world <= hi), axis=1)
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(f.pc[near]))
        f.down = pcd.voxel_down_sample(ICP_VOXEL)
        if len(f.down.points) > ICP_POINTS:
            pick = np.random.default_rng(len(self.frames)).choice(len(f.down.points), ICP_POINTS, replace=False)
            f.down = f.down.select_by_index(np.sort(pick).tolist())
        f.down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * ICP_VOXEL, max_nn=20))
        if self._graph is None:
            self._graph = reg.PoseGraph()
            self._graph.nodes.append(reg.PoseGraphNode(np.eye(4)))  # node 0: the world
        g = self._graph
        k = len(self.frames)  # this frame's node
        prev = self.frames[:-1]
        # the initial guess: the previous frame's registered pose moved by the estimated relative motion (VIO)
        if prev and self.estimate.kind == "vio":
            p = prev[-1]
            f.pose = p.pose @ np.linalg.inv(p.estimated) @ f.estimated
        g.nodes.append(reg.PoseGraphNode(f.pose.copy()))
        st, sr = self._sigmas(f.distance)
        g.edges.append(reg.PoseGraphEdge(k, 0, f.estimated, self._info(st, sr, f.estimated), uncertain=False))
        if prev and self.estimate.kind == "vio":
            p = prev[-1]
            st_r, sr_r = self._sigmas(f.distance - p.distance)
            rel = np.linalg.inv(f.estimated) @ p.estimated  # edge (source p, target f): inv(P_f) P_p
            g.edges.append(reg.PoseGraphEdge(k - 1, k, rel, self._info(st_r, sr_r, p.estimated), uncertain=False))
        def usable(fr):  # too few points to fit (a frame that saw little of the plant) gives no ICP edge
            return fr.down is not None and len(fr.down.points) >= MIN_ICP_POINTS and fr.down.has_normals()

        near = [j for j in sorted(range(len(prev)), key=lambda j: np.linalg.norm(prev[j].pose[:3, 3] - f.pose[:3, 3]))
                if usable(prev[j])] if usable(f) else []
        for j in near[:ICP_NEIGHBOURS]:
            q = prev[j]
            init = np.linalg.inv(q.pose) @ f.pose  # f's camera frame into q's
            res = reg.registration_icp(f.down, q.down, ICP_DISTANCE, init,
                                       reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=ICP_DISTANCE / 2)),
                                       reg.ICPConvergenceCriteria(max_iteration=20))
            self.icp_edges["tried"] += 1
            if res.fitness < MIN_FITNESS:
                self.icp_edges["low_fitness"] += 1
                continue
            corr = np.linalg.inv(init) @ np.asarray(res.transformation)
            dt, dr = np.linalg.norm(corr[:3, 3]), np.radians(pose_error(corr, np.eye(4))[1])
            st_r, sr_r = self._sigmas(abs(f.distance - q.distance) if self.estimate.kind == "vio" else 0.0)
            if self.estimate.kind == "mocap":
                st_r, sr_r = np.sqrt(2) * st_r, np.sqrt(2) * sr_r
            if dt > GATE_SIGMAS * np.hypot(st_r, ICP_ERROR_T) + FLOOR_T or dr > GATE_SIGMAS * np.hypot(sr_r, ICP_ERROR_R) + FLOOR_R:
                self.icp_edges["outside_prior"] += 1
                continue  # farther than the estimate and the fit's own error allow: a failed fit, not trusted
            self.icp_edges["kept"] += 1
            # Open3D's information is J^T J over the correspondences (metres); divided by the fit's residual
            # variance it is the inverse covariance of the fit, comparable with the priors' 1 / sigma^2
            info = reg.get_information_matrix_from_point_clouds(f.down, q.down, ICP_DISTANCE, res.transformation)
            info = np.asarray(info) / max(res.inlier_rmse, FLOOR_T) ** 2
            g.edges.append(reg.PoseGraphEdge(k, j + 1, np.asarray(res.transformation), info, uncertain=True))
        if len(g.edges) > 1:
            o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
            reg.global_optimization(g, reg.GlobalOptimizationLevenbergMarquardt(),
                                    reg.GlobalOptimizationConvergenceCriteria(),
                                    reg.GlobalOptimizationOption(max_correspondence_distance=ICP_DISTANCE,
                                                                 edge_prune_threshold=0.25, reference_node=0))
        world = np.asarray(g.nodes[0].pose)
        for n, fr in enumerate(self.frames, start=1):  # the anchor may move in the optimiser: pin it back
            fr.pose = np.linalg.inv(world) @ np.asarray(g.nodes[n].pose)

    # ------------------------------------------------------------ the result
    def pose_errors(self) -> list[dict]:
        """Per frame: the estimate's and the registered pose's error against the truth (metres, degrees)."""
        out = []
        for f in self.frames:
            e_t, e_r = pose_error(f.estimated, f.true)
            r_t, r_r = pose_error(f.pose, f.true)
            out.append({"view": f.view, "estimate_error_m": e_t, "estimate_error_deg": e_r,
                        "registered_error_m": r_t, "registered_error_deg": r_r})
        return out

    def raw_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Every frame's leaf points at its registered pose, and their labels (not merged)."""
        pts = [self.world_points(f)[f.labels >= 0] for f in self.frames]
        lab = [f.labels[f.labels >= 0] for f in self.frames]
        return (np.concatenate(pts) if pts else np.zeros((0, 3))), (np.concatenate(lab) if lab else np.zeros(0, np.int32))

    def cloud(self) -> tuple[np.ndarray, np.ndarray]:
        """The reconstruction by ``method``: (R, 3) metres world leaf points and their (R,) labels."""
        t = time.perf_counter()
        if self.method == "fused":
            pts, lab = self._fused()
        elif self.method == "tsdf":
            pts, lab = self._tsdf()
        else:
            pts, lab = self.raw_points()
        pts, lab = merge_on_grid(pts, lab, RECON_VOXEL)
        self.seconds["fusion"] += time.perf_counter() - t
        return pts, lab

    def _sigma(self, z: np.ndarray, f: _Frame) -> np.ndarray:
        if self.noise is None:
            return np.full(len(z), 1e-4)
        return np.maximum(self.noise.sigma(z, f.frame.intrinsics), 1e-4)

    def _fused(self) -> tuple[np.ndarray, np.ndarray]:
        pts, labs = [], []
        worlds = [self.world_points(f) for f in self.frames]
        for i, f in enumerate(self.frames):
            leaf = f.labels >= 0
            x = worlds[i][leaf]
            w = 1.0 / self._sigma(f.pc[leaf, 2], f) ** 2
            acc, wsum = x * w[:, None], w.copy()
            for j, g in enumerate(self.frames):
                if j == i:
                    continue
                k = g.frame.intrinsics
                r, t = g.pose[:3, :3], g.pose[:3, 3]
                xc = (x - t) @ r  # into g's camera frame
                z = xc[:, 2]
                with np.errstate(divide="ignore", invalid="ignore"):
                    col = np.floor(xc[:, 0] * k.fx / z + k.cx).astype(np.int64, copy=False)
                    row = np.floor(xc[:, 1] * k.fy / z + k.cy).astype(np.int64, copy=False)
                inside = (z > 0) & (col >= 0) & (col < k.width) & (row >= 0) & (row < k.height)
                if not inside.any():
                    continue
                idx = np.flatnonzero(inside)
                zg = g.frame.depth[row[idx], col[idx]]
                sg = self._sigma(np.nan_to_num(zg, nan=1.0), g)
                with np.errstate(invalid="ignore"):
                    agree = np.abs(zg - z[idx]) < self.fusion_agreement * sg
                idx, zg, sg = idx[agree], zg[agree], sg[agree]
                if not len(idx):
                    continue
                cam = np.stack([(col[idx] + 0.5 - k.cx) * zg / k.fx, (row[idx] + 0.5 - k.cy) * zg / k.fy, zg], 1)
                q = cam @ r.T + t
                wq = 1.0 / sg**2
                acc[idx] += q * wq[:, None]
                wsum[idx] += wq
            pts.append(acc / wsum[:, None])
            labs.append(f.labels[leaf])
        return (np.concatenate(pts) if pts else np.zeros((0, 3))), (np.concatenate(labs) if labs else np.zeros(0, np.int32))

    def _tsdf(self) -> tuple[np.ndarray, np.ndarray]:
        import open3d as o3d
        import open3d.core as o3c

        if not self.frames:
            return np.zeros((0, 3)), np.zeros(0, np.int32)
        vox = self.tsdf_voxel
        # room for 1,000 blocks of 16^3 voxels to start with (32 MB); Open3D's hash map grows as blocks come.  A
        # fixed 50,000 allocated 1.6 GB and took 1.3 s per call, where five 424 x 240 frames filled 347 blocks
        grid = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight"), (o3c.float32, o3c.float32), ((1,), (1,)), vox, 16,
                                             1000, o3c.Device("CPU:0"))
        for f in self.frames:
            k = f.frame.intrinsics
            # Open3D puts pixel centres at integers; the renderer's rays pass through (j + 0.5, i + 0.5)
            intr = o3c.Tensor([[k.fx, 0, k.cx - 0.5], [0, k.fy, k.cy - 0.5], [0, 0, 1]], o3c.float64)
            extr = o3c.Tensor(np.linalg.inv(f.pose), o3c.float64)
            # only what lies in the model's box is integrated (the table and beyond would fill the grid's blocks)
            z = np.zeros(f.frame.depth.shape, np.float32)
            lo, hi = self._box
            inside = np.all((self.world_points(f) >= lo) & (self.world_points(f) <= hi), axis=1)
            z[f.ij[inside, 0], f.ij[inside, 1]] = f.pc[inside, 2]
            depth = o3d.t.geometry.Image(o3c.Tensor(z))
            blocks = grid.compute_unique_block_coordinates(depth, intr, extr, 1.0, k.far, float(4.0))
            grid.integrate(blocks, depth, intr, extr, 1.0, k.far, float(4.0))
        pcd = grid.extract_point_cloud(weight_threshold=0.5)
        pts = pcd.point.positions.numpy().astype(np.float64) if "positions" in pcd.point else np.zeros((0, 3))
        # Open3D hands the surface points over in an order that changes between calls (its threads fill the list);
        # sorted by (x, y, z), the merge that keeps each cell's first point keeps the same point every run
        pts = pts[np.lexsort(pts.T[::-1])]
        raw, lab = self.raw_points()
        if not len(pts) or not len(raw):
            return np.zeros((0, 3)), np.zeros(0, np.int32)
        d, j = cKDTree(raw).query(pts, k=1, distance_upper_bound=self.label_tolerance)
        ok = np.isfinite(d)  # leaf points only: the nearest labelled frame point is close
        return pts[ok], lab[j[ok]]


def cell_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    """(N,) int64 key of each point's ``voxel`` cell (21 bits per axis: cells within +-1 km at 1 mm)."""
    return point_cell_codes(points, voxel)


def merge_on_grid(points: np.ndarray, labels: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """The first point of each ``voxel`` cell (in the order given), and its label."""
    if not len(points):
        return np.zeros((0, 3)), np.zeros(0, np.int32)
    _, first = np.unique(cell_keys(points, voxel), return_index=True)
    first = np.sort(first)
    return points[first], np.asarray(labels)[first].astype(np.int32)
