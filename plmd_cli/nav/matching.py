"""Goal-image matching for Instance-ImageNav with OpenCV: ORB keypoints, Lowe's ratio test, a
colour check and a RANSAC homography; the number of homography inliers is the match strength.

- Both images are upsampled 2x first: 160 x 120 frames give ORB too few keypoints.
- Keypoints are kept only inside the goal category's pixels (the agent's own segmentation of each
  image, eroded by a pixel): the houses share floor and wall textures, and keypoints on them, or
  on an object's rim with the wall behind it, match any view of any room.
- ORB sees grey levels, and the block patterns of two objects look alike in grey: a match whose
  two keypoints differ in chromaticity (r, g, b) / (r + g + b), which shading does not change,
  by more than CHROMA_TOLERANCE (L1) is dropped.
Calibration (benchmarks/navigate.py --calibrate-iin, training houses): docs/navigate/README.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from plmd_cli.nav.config import IinConfig

UPSAMPLE = 2
RANSAC_PX = 6.0  # reprojection tolerance on the upsampled image
CHROMA_TOLERANCE = 0.06


@dataclass
class Match:
    inliers: int
    good: int  # matches that passed the ratio test
    pixels: np.ndarray  # (K, 2) (row, col) of the inlier keypoints in the current frame


class GoalMatcher:
    def __init__(self, goal_rgb: np.ndarray, goal_mask: np.ndarray, config: IinConfig = IinConfig()) -> None:
        self.config = config
        self.orb = cv2.ORB_create(nfeatures=config.features, edgeThreshold=8, patchSize=15, fastThreshold=5)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        if int(goal_mask.sum()) < config.min_category_pixels:
            goal_mask = np.ones(goal_mask.shape, dtype=bool)  # the segmenter missed the goal: use the whole image
        self.goal_kp, self.goal_desc, self.goal_chroma = self._features(goal_rgb, goal_mask)

    def _features(self, rgb: np.ndarray, mask: np.ndarray):
        rgb = np.ascontiguousarray(rgb)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        gray = cv2.resize(gray, None, fx=UPSAMPLE, fy=UPSAMPLE, interpolation=cv2.INTER_LINEAR)
        m = cv2.erode(mask.astype(np.uint8) * 255, np.ones((3, 3), np.uint8))
        m = cv2.resize(m, None, fx=UPSAMPLE, fy=UPSAMPLE, interpolation=cv2.INTER_NEAREST)
        kp, desc = self.orb.detectAndCompute(gray, m)
        blur = cv2.blur(rgb.astype(np.float32), (3, 3))
        return kp, desc, blur / np.maximum(blur.sum(axis=2, keepdims=True), 1.0)

    @staticmethod
    def _chroma_at(chroma: np.ndarray, pts: np.ndarray) -> np.ndarray:
        h, w = chroma.shape[:2]
        r = np.clip((pts[:, 1] / UPSAMPLE).astype(np.int64), 0, h - 1)
        c = np.clip((pts[:, 0] / UPSAMPLE).astype(np.int64), 0, w - 1)
        return chroma[r, c]

    def match(self, rgb: np.ndarray, mask: np.ndarray) -> Match:
        empty = Match(0, 0, np.zeros((0, 2), np.int64))
        if self.goal_desc is None or len(self.goal_kp) < 2 or not mask.any():
            return empty
        kp, desc, chroma = self._features(rgb, mask)
        if desc is None or len(kp) < 2:
            return empty
        pairs = self.matcher.knnMatch(self.goal_desc, desc, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.config.ratio * p[1].distance]
        if len(good) < 4:
            return Match(0, len(good), empty.pixels)
        src = np.float32([self.goal_kp[g.queryIdx].pt for g in good])
        dst = np.float32([kp[g.trainIdx].pt for g in good])
        same = np.abs(self._chroma_at(self.goal_chroma, src) - self._chroma_at(chroma, dst)).sum(axis=1) < CHROMA_TOLERANCE
        src, dst = src[same], dst[same]
        if len(src) < 4:
            return Match(0, len(good), empty.pixels)
        _h, inl = cv2.findHomography(src, dst, cv2.RANSAC, RANSAC_PX)
        if inl is None:
            return Match(0, len(good), empty.pixels)
        keep = inl.ravel().astype(bool)
        xy = dst[keep] / UPSAMPLE
        h, w = mask.shape
        rc = np.stack([np.clip(xy[:, 1].astype(np.int64), 0, h - 1), np.clip(xy[:, 0].astype(np.int64), 0, w - 1)], axis=1)
        return Match(int(keep.sum()), len(good), rc)
