// posewatch/data/dataset_flags.h — the command-line flags that describe or override a dataset, shared by every
// command that takes `--data` (losses, score, train, evaluate) so they all read datasets the same way.
//
//   data::DatasetOverrides overrides;
//   app.add_option("--data", data_path_, "...")->required();
//   data::AddDatasetOverrideFlags(app, &overrides);            // --predictions, --body-model, --regressor, ...
//   ...
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(data_path_, overrides));
//
// A template over the CLI11 app type (CLI::App) so that the data library itself does not depend on CLI11;
// only the CLI, which includes this header, instantiates it.
// Thread-safety: call during flag configuration, before parsing.
#pragma once

#include <string>

#include "posewatch/data/dataset.h"

namespace posewatch::data {

/// Adds the override flags to `app` (a CLI::App), writing into `overrides` (which must outlive parsing).
template <typename App>
void AddDatasetOverrideFlags(App& app, DatasetOverrides* overrides) {
  app.add_option("--predictions", overrides->predictions,
                 "Estimator outputs: an .npz or a folder of per-batch .npz (GraphCMR or SPIN names); "
                 "overrides the dataset's");
  app.add_option("--image-root", overrides->image_root, "Folder the dataset's 'imgname' paths are relative to");
  app.add_option("--mask-root", overrides->mask_root,
                 "Folder the dataset's 'maskname' / 'partname' paths are relative to (default: the image root)");
  app.add_option("--body-model", overrides->body_model,
                 "Body model of the estimator: 'builtin' or an SMPL-layout .npz (e.g. SMPL_NEUTRAL.npz)");
  app.add_option("--body-model-male", overrides->body_model_male,
                 "SMPL-layout .npz for the ground-truth meshes of samples with gender 'm' (3DPW)");
  app.add_option("--body-model-female", overrides->body_model_female,
                 "SMPL-layout .npz for the ground-truth meshes of samples with gender 'f' (3DPW)");
  app.add_option("--regressor", overrides->regressor,
                 "Human3.6M joint regressor .npy [17,V] (J_regressor_h36m.npy) for MPJPE / REC");
  app.add_option("--mesh", overrides->mesh,
                 "Predicted mesh to use: auto, pred_vertices, pred_vertices_smpl or parameters (default auto)");
  app.add_option("--name", overrides->name, "Dataset name shown in reports (default: from the description)");
}

}  // namespace posewatch::data
