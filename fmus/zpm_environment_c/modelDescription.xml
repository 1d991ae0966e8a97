<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ZpmEnvironmentC" guid="{3f3253f4-4831-44f9-bf34-ee00ebd14609}" description="ZPM environment (gravity-gradient, aerodynamic and Eq. 33 disturbance torques, body frame, and their rate), written in C: the interface of ZpmEnvironment" author="zpm-cosim" version="0.1.0" license="MIT" generationTool="zpm-cosim cosim/c_fmu.py (gcc)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="ZpmEnvironmentC" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" />
  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit />
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2" />
    </Unit>
    <Unit name="N.m/s">
      <BaseUnit kg="1" m="2" s="-3" />
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2" />
    </Unit>
    <Unit name="kg/m3">
      <BaseUnit kg="1" m="-3" />
    </Unit>
    <Unit name="m">
      <BaseUnit m="1" />
    </Unit>
    <Unit name="m2">
      <BaseUnit m="2" />
    </Unit>
    <Unit name="m3/s2">
      <BaseUnit m="3" s="-2" />
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1" />
    </Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1" />
    </Unit>
    <Unit name="s">
      <BaseUnit s="1" />
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Log messages with fmi2Warning status." />
    <Category name="logStatusDiscard" description="Log messages with fmi2Discard status." />
    <Category name="logStatusError" description="Log messages with fmi2Error status." />
    <Category name="logStatusFatal" description="Log messages with fmi2Fatal status." />
    <Category name="logAll" description="Log all messages." />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="6000.0" stepSize="0.25" />
  <ModelVariables>
    <ScalarVariable name="J_B[1,1]" valueReference="0" description="inertia J of the station in the gravity-gradient model, entry (1,1) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="24180443.0" unit="kg.m2" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="J_B[1,2]" valueReference="1" description="inertia J of the station in the gravity-gradient model, entry (1,2) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="3780010.0" unit="kg.m2" />
    </ScalarVariable>
    <ScalarVariable name="J_B[1,3]" valueReference="2" description="inertia J of the station in the gravity-gradient model, entry (1,3) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="3896127.0" unit="kg.m2" />
    </ScalarVariable>
    <ScalarVariable name="J_B[2,2]" valueReference="3" description="inertia J of the station in the gravity-gradient model, entry (2,2) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="37607882.0" unit="kg.m2" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="J_B[2,3]" valueReference="4" description="inertia J of the station in the gravity-gradient model, entry (2,3) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="-1171169.0" unit="kg.m2" />
    </ScalarVariable>
    <ScalarVariable name="J_B[3,3]" valueReference="5" description="inertia J of the station in the gravity-gradient model, entry (3,3) (J symmetric) [kg.m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="51562389.0" unit="kg.m2" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="orbit_rate" valueReference="6" description="orbit rate n of the circular orbit [rad/s]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0011461" unit="rad/s" min="0.0" max="0.1" />
    </ScalarVariable>
    <ScalarVariable name="area" valueReference="7" description="constant projected area A [m2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="500.0" unit="m2" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="drag_coefficient" valueReference="8" description="drag coefficient Cd [1]" causality="parameter" variability="fixed" initial="exact">
      <Real start="2.2" unit="1" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="density" valueReference="9" description="atmospheric density rho [kg/m3]" causality="parameter" variability="fixed" initial="exact">
      <Real start="2e-11" unit="kg/m3" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="r_cp_B[1]" valueReference="10" description="centre of pressure relative to the centre of mass, body frame, component 1 [m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="-9.7" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="r_cp_B[2]" valueReference="11" description="centre of pressure relative to the centre of mass, body frame, component 2 [m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.71" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="r_cp_B[3]" valueReference="12" description="centre of pressure relative to the centre of mass, body frame, component 3 [m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.74" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="rotating_atmosphere" valueReference="13" description="true: the air co-rotates with the Earth (omega_E x r); false: the air is at rest in the inertial frame" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true" />
    </ScalarVariable>
    <ScalarVariable name="earth_rate" valueReference="14" description="Earth rotation rate omega_E [rad/s]" causality="parameter" variability="fixed" initial="exact">
      <Real start="7.2921159e-05" unit="rad/s" min="0.0" max="0.001" />
    </ScalarVariable>
    <ScalarVariable name="inclination" valueReference="15" description="orbit inclination i [rad]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.9005898940290741" unit="rad" min="0.0" max="3.141592653589793" />
    </ScalarVariable>
    <ScalarVariable name="arg_latitude0" valueReference="16" description="argument of latitude u0 at t0 [rad]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="rad" min="-6.283185307179586" max="6.283185307179586" />
    </ScalarVariable>
    <ScalarVariable name="earth_mu" valueReference="17" description="Earth's gravitational parameter; orbit radius r = (mu / n^2)^(1/3) [m3/s2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="398600441800000.0" unit="m3/s2" min="0.0" />
    </ScalarVariable>
    <ScalarVariable name="t0" valueReference="18" description="maneuver start (argument of latitude u0, disturbance profile) [s]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="s" />
    </ScalarVariable>
    <ScalarVariable name="tf" valueReference="19" description="maneuver end (disturbance profile) [s]" causality="parameter" variability="fixed" initial="exact">
      <Real start="6000.0" unit="s" />
    </ScalarVariable>
    <ScalarVariable name="v_d_B[1]" valueReference="20" description="amplitude v_d of the Eq. 33 disturbance, body frame (4 Nm each in Section 4.2, 1.5 Nm in Tables 4-5), component 1 [N.m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="v_d_B[2]" valueReference="21" description="amplitude v_d of the Eq. 33 disturbance, body frame (4 Nm each in Section 4.2, 1.5 Nm in Tables 4-5), component 2 [N.m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="v_d_B[3]" valueReference="22" description="amplitude v_d of the Eq. 33 disturbance, body frame (4 Nm each in Section 4.2, 1.5 Nm in Tables 4-5), component 3 [N.m]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="sigma_BO[1]" valueReference="23" description="MRP of b relative to o at which the torque is evaluated, component 1 [1]" causality="input" variability="continuous">
      <Real start="0.013519999999999999" unit="1" />
    </ScalarVariable>
    <ScalarVariable name="sigma_BO[2]" valueReference="24" description="MRP of b relative to o at which the torque is evaluated, component 2 [1]" causality="input" variability="continuous">
      <Real start="-0.041440000000000005" unit="1" />
    </ScalarVariable>
    <ScalarVariable name="sigma_BO[3]" valueReference="25" description="MRP of b relative to o at which the torque is evaluated, component 3 [1]" causality="input" variability="continuous">
      <Real start="0.057420000000000006" unit="1" />
    </ScalarVariable>
    <ScalarVariable name="omega_BI_B[1]" valueReference="26" description="inertial angular velocity of b, body frame (only for tau_env_dot_B), component 1 [rad/s]" causality="input" variability="continuous">
      <Real start="-0.0002541" unit="rad/s" />
    </ScalarVariable>
    <ScalarVariable name="omega_BI_B[2]" valueReference="27" description="inertial angular velocity of b, body frame (only for tau_env_dot_B), component 2 [rad/s]" causality="input" variability="continuous">
      <Real start="-0.0011145" unit="rad/s" />
    </ScalarVariable>
    <ScalarVariable name="omega_BI_B[3]" valueReference="28" description="inertial angular velocity of b, body frame (only for tau_env_dot_B), component 3 [rad/s]" causality="input" variability="continuous">
      <Real start="8.26e-05" unit="rad/s" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_B[1]" valueReference="29" description="total environmental torque gg + aero + dist, body frame, component 1 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_B[2]" valueReference="30" description="total environmental torque gg + aero + dist, body frame, component 2 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_B[3]" valueReference="31" description="total environmental torque gg + aero + dist, body frame, component 3 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_gg_B[1]" valueReference="32" description="gravity-gradient torque, body frame, component 1 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_gg_B[2]" valueReference="33" description="gravity-gradient torque, body frame, component 2 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_gg_B[3]" valueReference="34" description="gravity-gradient torque, body frame, component 3 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_aero_B[1]" valueReference="35" description="aerodynamic torque, body frame, component 1 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_aero_B[2]" valueReference="36" description="aerodynamic torque, body frame, component 2 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_aero_B[3]" valueReference="37" description="aerodynamic torque, body frame, component 3 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_dist_B[1]" valueReference="38" description="Eq. 33 disturbance torque, body frame, component 1 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_dist_B[2]" valueReference="39" description="Eq. 33 disturbance torque, body frame, component 2 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_dist_B[3]" valueReference="40" description="Eq. 33 disturbance torque, body frame, component 3 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_modelled_B[1]" valueReference="41" description="gg + aero: the torque model of planner and guidance, body frame, component 1 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_modelled_B[2]" valueReference="42" description="gg + aero: the torque model of planner and guidance, body frame, component 2 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_modelled_B[3]" valueReference="43" description="gg + aero: the torque model of planner and guidance, body frame, component 3 [N.m]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_dot_B[1]" valueReference="44" description="time derivative of tau_env_B along the motion (sigma_BO, omega_BI_B, t), body frame, component 1 [N.m/s]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m/s" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_dot_B[2]" valueReference="45" description="time derivative of tau_env_B along the motion (sigma_BO, omega_BI_B, t), body frame, component 2 [N.m/s]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m/s" />
    </ScalarVariable>
    <ScalarVariable name="tau_env_dot_B[3]" valueReference="46" description="time derivative of tau_env_B along the motion (sigma_BO, omega_BI_B, t), body frame, component 3 [N.m/s]" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m/s" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="30" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="31" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="32" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="33" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="34" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="35" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="36" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="37" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="38" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="39" dependencies="" dependenciesKind="" />
      <Unknown index="40" dependencies="" dependenciesKind="" />
      <Unknown index="41" dependencies="" dependenciesKind="" />
      <Unknown index="42" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="43" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="44" dependencies="24 25 26" dependenciesKind="dependent dependent dependent" />
      <Unknown index="45" dependencies="24 25 26 27 28 29" dependenciesKind="dependent dependent dependent dependent dependent dependent" />
      <Unknown index="46" dependencies="24 25 26 27 28 29" dependenciesKind="dependent dependent dependent dependent dependent dependent" />
      <Unknown index="47" dependencies="24 25 26 27 28 29" dependenciesKind="dependent dependent dependent dependent dependent dependent" />
    </Outputs>
    <InitialUnknowns>
      <Unknown index="30" />
      <Unknown index="31" />
      <Unknown index="32" />
      <Unknown index="33" />
      <Unknown index="34" />
      <Unknown index="35" />
      <Unknown index="36" />
      <Unknown index="37" />
      <Unknown index="38" />
      <Unknown index="39" />
      <Unknown index="40" />
      <Unknown index="41" />
      <Unknown index="42" />
      <Unknown index="43" />
      <Unknown index="44" />
      <Unknown index="45" />
      <Unknown index="46" />
      <Unknown index="47" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
