# Perception accuracy: how much do a real depth camera's noise, holes and resolution change
# what the vision cones see, and which preprocessing helps?
#   vcnav run perception_benchmark      (or: vcnav run pipelines/perception_benchmark.yaml)
# Open loop: at every 10th state of one flight through the fig10 crowd, the clean image is
# degraded by each sensor model (Kinect v1 and RealSense D435 presets at 0-4x their published
# axial noise, with dropout or flying pixels added, and two lower resolutions), preprocessed,
# scanned, and compared with the exact scan of the true meshes (FCL capsules). Closed loop:
# both vision-cone planners fly two scenarios on the raw degraded cameras.
# Writes accuracy.csv, closed_loop.csv, report.md and accuracy_vs_noise.png (README's figure).
name: perception-benchmark
out: vcnav-out/perception-benchmark
jobs:
  - accuracy:
      out: fig10
      source: fig10_crowd_a
      every: 10
      seed: 0
      sensors:
        - none
        - kinect_v1
        - d435
        - kinect_v1+dropout:0.05
        - d435+flying_pixels:0.1
        - resolution:320x240
        - resolution:160x120
      noise_scales: [0, 1, 2, 4]
      filters: [none, median, bilateral, close, inpaint, inpaint+median]
      closed_loop:
        scenarios: [fig08_single, fig10_crowd_a]
        planners: [vcone, vcone-modified]
        sensors: [none, kinect_v1, d435]
        filters: [none]
        seeds: [0]
