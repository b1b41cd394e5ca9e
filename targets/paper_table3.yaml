# What the paper measured on its rig, as targets for `hpm fit`: Table 3's
# twelve IAE values (eq. 31, mm s), the valve constants its calibration gave
# (Section 5.2, eq. 30), and what Section 5.3 says of the lost Table 4 as
# relations between IAE values. A targets file of your own rig has the same
# form; leave out what you did not measure.
name: paper_table3
description: >-
  Table 3 (experiment 1) of "Force computation and continuous path tracking for
  hydraulic parallel manipulators" (Control Eng. Practice 2008), read back from the
  garbled text: cylinder 3 of trajectory 1 falling to 52.7 % fixes the column order.
# Each IAE is eq. 31 on the rig's stroke readings (the paper's potentiometers):
# `integrates: reading`, the default.
integrates: reading
measurement_error:
  # Each measured value is the model's times exp(eps), eps ~ N(0, 0.1^2): a
  # tenth in log. The paper gives one run per value and no repeat; a
  # hydraulic rig's IAE varies by several per cent from run to run (oil
  # temperature, seal wear), and the values are read back from garbled text.
  log_sd: 0.1
  # The rigs a fit draws under this model (hpm.analysis.fit.ensemble): each
  # run on every target run, so each prediction gets a 90 % interval.
  ensemble: 300
  source: stated here; the paper reports no repeat runs
iae:
  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 41.0597}
  - {trajectory: 1, controller: a, cylinder: 2, iae_mm_s: 46.7235}
  - {trajectory: 1, controller: a, cylinder: 3, iae_mm_s: 47.2582}
  - {trajectory: 1, controller: b, cylinder: 1, iae_mm_s: 39.8707}
  - {trajectory: 1, controller: b, cylinder: 2, iae_mm_s: 43.7352}
  - {trajectory: 1, controller: b, cylinder: 3, iae_mm_s: 24.9348}
  - {trajectory: 2, controller: a, cylinder: 1, iae_mm_s: 162.8768}
  - {trajectory: 2, controller: a, cylinder: 2, iae_mm_s: 202.9674}
  - {trajectory: 2, controller: a, cylinder: 3, iae_mm_s: 88.6916}
  - {trajectory: 2, controller: b, cylinder: 1, iae_mm_s: 97.3378}
  - {trajectory: 2, controller: b, cylinder: 2, iae_mm_s: 176.5577}
  - {trajectory: 2, controller: b, cylinder: 3, iae_mm_s: 83.3361}
calibration:
  # Section 5.2: "The following empirical constants were obtained from
  # calibration", u_v = k1 x_p_dot + k2 F_L fitted on constant-command runs.
  # `--fit-on calibration` fits them; otherwise the fitted rig predicts them.
  source: Section 5.2, eq. 30
  k1_V_per_mm_s: [0.0206, 0.0191, 0.0202]
  k2_V_per_N: [0.0470, 0.0314, 0.0314]
relations:
  # Section 5.3 on Table 4 (controllers c and d; the table is lost): the IAE
  # under CCPM with computed force (d) over that under CCPM alone (c).
  - name: t1_cylinder_1_improves_markedly
    numerator: {trajectory: 1, controller: d, cylinder: 1}
    denominator: {trajectory: 1, controller: c, cylinder: 1}
    below: 0.8
    source: '"In trajectory 1, while cylinder 1 obtained significant improvement" (below 0.8: more than a fifth less)'
  - name: t1_cylinder_2_worse
    numerator: {trajectory: 1, controller: d, cylinder: 2}
    denominator: {trajectory: 1, controller: c, cylinder: 2}
    above: 1.0
    source: '"cylinders 2 and 3 have bigger IAE values"'
  - name: t1_cylinder_3_worse_186
    numerator: {trajectory: 1, controller: d, cylinder: 3}
    denominator: {trajectory: 1, controller: c, cylinder: 3}
    about: 1.86
    tolerance: 0.1
    source: '"The IAE value of cylinder 3 became 1.86 times" (within 10 %)'
  - name: t2_mild_improvement
    numerator: {trajectory: 2, controller: d, cylinder: [1, 2, 3]}
    denominator: {trajectory: 2, controller: c, cylinder: [1, 2, 3]}
    above: 0.7
    below: 1.0
    source: >-
      "In trajectory 2, the IAE value of cylinders 2 and 3 has mild improvement but that
      of cylinder 3 is insignificant" (the sentence names cylinder 3 twice; read as a mild
      improvement of the three together: 0-30 % less)
