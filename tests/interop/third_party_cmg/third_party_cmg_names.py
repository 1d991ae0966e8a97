"""The variable names of the ThirdPartyCmg test FMU: ``THEIRS``, our name -> theirs (its
inputs and outputs; parameters keep our names). Bundled into the FMU and read by the test,
which connects it through the inverse, a scenario's ``[components.cmg.renames]``."""

_VEC = {"u_cmd_B": "torque_demand", "u_cmd_dot_B": "torque_demand_rate",
        "omega_BI_B": "body_rate", "omega_dot_BI_B": "body_acceleration",
        "h_cmg_B": "momentum", "h_cmg_dot_B": "momentum_rate",
        "h_cmg_dot_mean_B": "mean_momentum_rate", "u_B": "torque"}
THEIRS = {f"{ours}[{i}]": f"{theirs}[{i}]" for ours, theirs in _VEC.items() for i in (1, 2, 3)}
THEIRS.update({"envelope_active": "saturated", "rate_active": "rate_limited",
               "h_cmg_norm": "momentum_magnitude"})
