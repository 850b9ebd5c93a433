// posewatch/body/joint_sets.h — joint orders and index maps of SMPL, Human3.6M and the GraphCMR/SPIN
// 24-slot ground-truth layout (../shared/reference/graphcmr-conventions.md §1, §4, §5).
#pragma once

#include <array>

namespace posewatch::body {

/// The 24 kinematic joints of SMPL (and of the built-in model), in SMPL order.
inline constexpr int kNumSmplJoints = 24;
inline constexpr std::array<const char*, 24> kSmplJointNames = {
    "pelvis",     "left_hip",    "right_hip",      "spine1",        "left_knee",   "right_knee",
    "spine2",     "left_ankle",  "right_ankle",    "spine3",        "left_foot",   "right_foot",
    "neck",       "left_collar", "right_collar",   "head",          "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist",     "right_wrist",   "left_hand",   "right_hand"};
/// SMPL's kinematic tree: parent of each joint (-1 for the root). Parents precede children.
inline constexpr std::array<int, 24> kSmplParents = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8,
                                                     9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};

/// The 17 Human3.6M joints produced by J_regressor_h36m, in its row order.
inline constexpr int kNumH36mJoints = 17;
inline constexpr std::array<const char*, 17> kH36mJointNames = {
    "pelvis",   "left_hip",  "left_knee",     "left_ankle", "right_hip",      "right_knee",
    "right_ankle", "spine",  "thorax",        "neck_nose",  "head",           "left_shoulder",
    "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist"};
/// Index of the pelvis in the H36M-17 set (the centre for pelvis-centred joints).
inline constexpr int kH36mPelvis = 0;

/// The 24-slot ground-truth joint layout shared by dataset keys `S` and `part`.
inline constexpr int kNumGtJoints = 24;
inline constexpr std::array<const char*, 24> kGtJointNames = {
    "right_ankle", "right_knee", "right_hip",  "left_hip",   "left_knee", "left_ankle",
    "right_wrist", "right_elbow", "right_shoulder", "left_shoulder", "left_elbow", "left_wrist",
    "neck_lsp",    "headtop_lsp", "pelvis_mpii", "thorax_mpii", "spine_h36m", "jaw_h36m",
    "head_h36m",   "nose",       "left_eye",   "right_eye",  "left_ear",  "right_ear"};
/// Slots of the 24-slot layout that hold Human3.6M's 17 joints, in H36M regressor order.
inline constexpr std::array<int, 17> kH36mToGt24 = {14, 3, 4, 5, 2, 1, 0, 16, 12, 17, 18, 9, 10, 11, 8, 7, 6};

/// The 14 evaluation joints (LSP order) picked from H36M-17 regressor output (GraphCMR's H36M_TO_J14).
inline constexpr std::array<int, 14> kH36mToJ14 = {6, 5, 4, 1, 2, 3, 16, 15, 14, 11, 12, 13, 8, 10};
/// The same 14 joints picked from the 24-slot ground truth (GraphCMR's J24_TO_J14; the 14th joint is the
/// H36M head, slot 18, not the LSP head top).
inline constexpr std::array<int, 14> kGt24ToJ14 = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 18};
/// The 14 LSP joints in the 24-slot layout (slots 0..13), for the LSP-14 regressor of the built-in model.
inline constexpr int kNumLspJoints = 14;

}  // namespace posewatch::body
