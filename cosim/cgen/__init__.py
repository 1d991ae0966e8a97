"""C FMUs generated from the zpm_models kernels (``zpm build --backend c``, issue 17).

* :mod:`cosim.cgen.models`: each FMU's life cycle (initialization, one RK4 sub-step, the
  outputs) traced as CasADi Functions on the same scalar kernels the Python FMUs call;
* :mod:`cosim.cgen.nominal`: the guidance's nominal exported as a resource the C code reads;
* :mod:`cosim.cgen.build`: C code generation (CasADi ``CodeGenerator``), the variable tables
  and modelDescription.xml from ``zpm_models.interfaces``, and the FMU archive around the one
  hand-written FMI 2.0 shell ``fmus/_cshell/zpm_cshell.c``.
"""
