"""The drive: the command waveform of one exciter (thesis §3.1.2-3.1.3, §3.2.6).

``inverse`` (inverse transfer function, Eqs. 3.3/3.4, 3.21/3.22; pre-roll; band proposals),
``filters`` (band-stop Eqs. 3.5-3.7, band limits, envelope), ``refine`` (QP refinement within
the rig's limits). The whole job, design to rig check, is :func:`shakerdesign.design`.
"""
