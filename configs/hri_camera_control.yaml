# Control for the HRI camera (overlay on config.yaml; docs/results.md "Human-robot interaction:
# the ceiling, the camera and the protocol"): the thesis' protocol as config.yaml has it, seen by
# the camera behind and above the arm's base that the experiment used before `hri.camera`, with
# the bars' orange links and the wide clothing and skin ranges it had. The ceiling does not see
# the camera, so its rows equal the quick profile's; the models' difference is the camera's.
# Use:      snakemake -j2 --configfile configs/hri_camera_control.yaml \
#             results-hri-camera-control/tables/hri_test.csv \
#             results-hri-camera-control/tables/hri_visibility.csv
results: results-hri-camera-control   # its own folder: the quick results/ stay as they are
hri:
  camera: {eye: [-0.2, 0.0, 2.0], target: [0.7, -1.2, 0.8], fovy: 55.0}
  arm_grey: null                      # the bars' orange (luma 0.735)
  people:
    grey: [0.15, 0.85]                # clothing and skin as wide as before hri.camera
    skin: [0.45, 0.80]
