<?xml version="1.0" encoding="UTF-8"?>
<!-- The single source of truth for BogieTrack's interface: fmu-bogie reads this file at
     build time (value references, start values, ranges, GUID), and `bogie pack` ships
     it as the FMU's modelDescription.xml. Value references are dense, in document
     order, unique across types. Change the GUID when the interface changes. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="BogieTrack"
  guid="{6fa83c56-ab72-4995-8837-fa2909b60ca7}"
  description="6-DOF vertical bogie-track model (Minden-Deutz bogie, Dumitriu 2019) running over synthesised ORE B176 track irregularities, with a damper-failure degree per axle. Exact (matrix-exponential) integration of the linear system."
  author="Bogie damper monitoring project"
  version="1.1.0"
  copyright="Bogie damper monitoring project"
  license="MIT"
  generationTool="model-description (hand-written XML)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="BogieTrack"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>

  <CoSimulation
    modelIdentifier="BogieTrack"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="3.6"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="mrad" factor="1000"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/><DisplayUnit name="kN" factor="0.001"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/><DisplayUnit name="MN/m" factor="1e-6"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/><DisplayUnit name="kN.s/m" factor="0.001"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors: bad arguments, wrong call order, invalid parameters, failed steps"/>
    <Category name="logStatusWarning" description="Warnings: values the model corrected or ignored"/>
    <Category name="logCalls" description="Every FMI function call with its arguments"/>
    <Category name="logEvents" description="Model events: parameter changes, discretisation updates, track extension"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.00048828125"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="m_b" valueReference="0" causality="parameter" variability="fixed" description="Bogie frame mass">
      <Real unit="kg" start="2400" min="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="J_b" valueReference="1" causality="parameter" variability="fixed" description="Bogie pitch moment of inertia">
      <Real unit="kg.m2" start="2280" min="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="m_w" valueReference="2" causality="parameter" variability="fixed" description="Wheelset mass">
      <Real unit="kg" start="1400" min="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="m_r" valueReference="3" causality="parameter" variability="fixed" description="Rail (track) mass under one axle">
      <Real unit="kg" start="175" min="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="a_b" valueReference="4" causality="parameter" variability="fixed" description="Half the bogie wheelbase (wheelbase 2 a_b)">
      <Real unit="m" start="1.25" min="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="k_b" valueReference="5" causality="parameter" variability="fixed" description="Primary suspension stiffness per wheel (per axle 2 k_b)">
      <Real unit="N/m" displayUnit="MN/m" start="616000" min="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="c_b" valueReference="6" causality="parameter" variability="fixed" description="Nominal primary damping per wheel (per axle 2 c_b)">
      <Real unit="N.s/m" displayUnit="kN.s/m" start="9050" min="0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="k_r" valueReference="7" causality="parameter" variability="fixed" description="Track vertical stiffness per wheel">
      <Real unit="N/m" displayUnit="MN/m" start="70000000" min="0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="c_r" valueReference="8" causality="parameter" variability="fixed" description="Track vertical damping per wheel">
      <Real unit="N.s/m" displayUnit="kN.s/m" start="60000" min="0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="k_H" valueReference="9" causality="parameter" variability="fixed" description="Linearised Hertz wheel-rail contact stiffness per wheel">
      <Real unit="N/m" displayUnit="MN/m" start="1500000000" min="0"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="damper1_failure" valueReference="10" causality="parameter" variability="tunable" description="Failure degree d1 of the axle-1 dampers: c_b1 = (1 - d1) c_b; takes effect from the next step">
      <Real unit="1" start="0" min="0" max="1"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="damper2_failure" valueReference="11" causality="parameter" variability="tunable" description="Failure degree d2 of the axle-2 dampers: c_b2 = (1 - d2) c_b; takes effect from the next step">
      <Real unit="1" start="0" min="0" max="1"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="track.lambda_min" valueReference="12" causality="parameter" variability="fixed" description="Shortest irregularity wavelength">
      <Real unit="m" start="3" min="0"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="track.lambda_max" valueReference="13" causality="parameter" variability="fixed" description="Longest irregularity wavelength">
      <Real unit="m" start="120" min="0"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="track.length" valueReference="14" causality="parameter" variability="fixed" description="Synthesised length: max|eta| = eta_adm over [0, length]; beyond it the same harmonic sum continues">
      <Real unit="m" start="2000" min="0" max="100000"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="track.fade_length" valueReference="15" causality="parameter" variability="fixed" description="Fade-in length L_0 at the start of the track (paper eq. 6); 0 for none">
      <Real unit="m" start="100" min="0"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="track.eta_adm" valueReference="16" causality="parameter" variability="fixed" description="Admissible isolated defect: the profile is scaled so that max|eta| = eta_adm (paper eq. 5)">
      <Real unit="m" displayUnit="mm" start="0.01" min="0" max="1"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="track.x0" valueReference="17" causality="parameter" variability="fixed" description="Track position of axle 2 at t = 0 (axle 1 is 2 a_b ahead)">
      <Real unit="m" start="0" min="-1000000" max="1000000"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="track.seed" valueReference="18" causality="parameter" variability="fixed" description="Seed of the random phases (ChaCha8): the same seed gives the same track everywhere">
      <Integer start="1"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="track.components" valueReference="19" causality="parameter" variability="fixed" description="Number N of harmonic components">
      <Integer start="300" min="1" max="20000"/></ScalarVariable>
    <!-- 21 --><ScalarVariable name="track.external" valueReference="20" causality="parameter" variability="fixed" description="Use the inputs eta1_ext, eta2_ext instead of the synthesised track">
      <Boolean start="false"/></ScalarVariable>
    <!-- 22 --><ScalarVariable name="V" valueReference="21" causality="input" variability="continuous" description="Running speed (held over a communication step)">
      <Real unit="m/s" displayUnit="km/h" start="38.05555555555556" min="0" max="150"/></ScalarVariable>
    <!-- 23 --><ScalarVariable name="F_s" valueReference="22" causality="input" variability="continuous" description="Static force of the secondary suspension on the bogie (held over a communication step)">
      <Real unit="N" displayUnit="kN" start="167000"/></ScalarVariable>
    <!-- 24 --><ScalarVariable name="eta1_ext" valueReference="23" causality="input" variability="continuous" description="External irregularity under axle 1 (used when track.external)">
      <Real unit="m" displayUnit="mm" start="0" min="-1" max="1"/></ScalarVariable>
    <!-- 25 --><ScalarVariable name="eta2_ext" valueReference="24" causality="input" variability="continuous" description="External irregularity under axle 2 (used when track.external)">
      <Real unit="m" displayUnit="mm" start="0" min="-1" max="1"/></ScalarVariable>
    <!-- 26 --><ScalarVariable name="a_b1" valueReference="25" causality="output" variability="continuous" description="Bogie frame acceleration above axle 1 (z down)">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 27 --><ScalarVariable name="a_b2" valueReference="26" causality="output" variability="continuous" description="Bogie frame acceleration above axle 2 (z down)">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 28 --><ScalarVariable name="z_b" valueReference="27" causality="output" variability="continuous" description="Bogie bounce displacement (from the unloaded position, z down)">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 29 --><ScalarVariable name="v_b" valueReference="28" causality="output" variability="continuous" description="Bogie bounce velocity">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 30 --><ScalarVariable name="theta_b" valueReference="29" causality="output" variability="continuous" description="Bogie pitch angle">
      <Real unit="rad" displayUnit="mrad"/></ScalarVariable>
    <!-- 31 --><ScalarVariable name="omega_b" valueReference="30" causality="output" variability="continuous" description="Bogie pitch rate">
      <Real unit="rad/s"/></ScalarVariable>
    <!-- 32 --><ScalarVariable name="z_w1" valueReference="31" causality="output" variability="continuous" description="Wheelset 1 displacement">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 33 --><ScalarVariable name="z_w2" valueReference="32" causality="output" variability="continuous" description="Wheelset 2 displacement">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 34 --><ScalarVariable name="z_r1" valueReference="33" causality="output" variability="continuous" description="Rail displacement under axle 1">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 35 --><ScalarVariable name="z_r2" valueReference="34" causality="output" variability="continuous" description="Rail displacement under axle 2">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 36 --><ScalarVariable name="eta1" valueReference="35" causality="output" variability="continuous" description="Irregularity under axle 1 now">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 37 --><ScalarVariable name="eta2" valueReference="36" causality="output" variability="continuous" description="Irregularity under axle 2 now">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 38 --><ScalarVariable name="Q1" valueReference="37" causality="output" variability="continuous" description="Wheel-rail contact force per wheel, axle 1: Q = -k_H (z_w - z_r - eta) (static part included)">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 39 --><ScalarVariable name="Q2" valueReference="38" causality="output" variability="continuous" description="Wheel-rail contact force per wheel, axle 2">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 40 --><ScalarVariable name="F_b1" valueReference="39" causality="output" variability="continuous" description="Primary suspension force of axle 1 (spring and damper, static part included)">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 41 --><ScalarVariable name="F_b2" valueReference="40" causality="output" variability="continuous" description="Primary suspension force of axle 2">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 42 --><ScalarVariable name="x" valueReference="41" causality="output" variability="continuous" description="Distance run since t = 0">
      <Real unit="m"/></ScalarVariable>
    <!-- 43 --><ScalarVariable name="v_w1" valueReference="42" causality="local" variability="continuous" description="Wheelset 1 velocity (a continuous state of Model Exchange)">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 44 --><ScalarVariable name="v_w2" valueReference="43" causality="local" variability="continuous" description="Wheelset 2 velocity (a continuous state of Model Exchange)">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 45 --><ScalarVariable name="v_r1" valueReference="44" causality="local" variability="continuous" description="Rail velocity under axle 1 (a continuous state of Model Exchange)">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 46 --><ScalarVariable name="v_r2" valueReference="45" causality="local" variability="continuous" description="Rail velocity under axle 2 (a continuous state of Model Exchange)">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 47 --><ScalarVariable name="der(z_b)" valueReference="46" causality="local" variability="continuous" description="Bogie bounce velocity: the derivative of z_b (Model Exchange)">
      <Real unit="m/s" derivative="28"/></ScalarVariable>
    <!-- 48 --><ScalarVariable name="der(theta_b)" valueReference="47" causality="local" variability="continuous" description="Bogie pitch rate: the derivative of theta_b (Model Exchange)">
      <Real unit="rad/s" derivative="30"/></ScalarVariable>
    <!-- 49 --><ScalarVariable name="der(z_w1)" valueReference="48" causality="local" variability="continuous" description="Wheelset 1 velocity: the derivative of z_w1 (Model Exchange)">
      <Real unit="m/s" derivative="32"/></ScalarVariable>
    <!-- 50 --><ScalarVariable name="der(z_w2)" valueReference="49" causality="local" variability="continuous" description="Wheelset 2 velocity: the derivative of z_w2 (Model Exchange)">
      <Real unit="m/s" derivative="33"/></ScalarVariable>
    <!-- 51 --><ScalarVariable name="der(z_r1)" valueReference="50" causality="local" variability="continuous" description="Rail velocity under axle 1: the derivative of z_r1 (Model Exchange)">
      <Real unit="m/s" derivative="34"/></ScalarVariable>
    <!-- 52 --><ScalarVariable name="der(z_r2)" valueReference="51" causality="local" variability="continuous" description="Rail velocity under axle 2: the derivative of z_r2 (Model Exchange)">
      <Real unit="m/s" derivative="35"/></ScalarVariable>
    <!-- 53 --><ScalarVariable name="der(v_b)" valueReference="52" causality="local" variability="continuous" description="Bogie bounce acceleration: the derivative of v_b (Model Exchange)">
      <Real unit="m/s2" derivative="29"/></ScalarVariable>
    <!-- 54 --><ScalarVariable name="der(omega_b)" valueReference="53" causality="local" variability="continuous" description="Bogie pitch acceleration: the derivative of omega_b (Model Exchange)">
      <Real unit="rad/s2" derivative="31"/></ScalarVariable>
    <!-- 55 --><ScalarVariable name="der(v_w1)" valueReference="54" causality="local" variability="continuous" description="Wheelset 1 acceleration: the derivative of v_w1 (Model Exchange)">
      <Real unit="m/s2" derivative="43"/></ScalarVariable>
    <!-- 56 --><ScalarVariable name="der(v_w2)" valueReference="55" causality="local" variability="continuous" description="Wheelset 2 acceleration: the derivative of v_w2 (Model Exchange)">
      <Real unit="m/s2" derivative="44"/></ScalarVariable>
    <!-- 57 --><ScalarVariable name="der(v_r1)" valueReference="56" causality="local" variability="continuous" description="Rail acceleration under axle 1: the derivative of v_r1 (Model Exchange)">
      <Real unit="m/s2" derivative="45"/></ScalarVariable>
    <!-- 58 --><ScalarVariable name="der(v_r2)" valueReference="57" causality="local" variability="continuous" description="Rail acceleration under axle 2: the derivative of v_r2 (Model Exchange)">
      <Real unit="m/s2" derivative="46"/></ScalarVariable>
    <!-- 59 --><ScalarVariable name="der(x)" valueReference="58" causality="local" variability="continuous" description="Speed along the track (= V): the derivative of x (Model Exchange)">
      <Real unit="m/s" derivative="42"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="26" dependencies="23 28 29 30 31 32 33 43 44"/>
      <Unknown index="27" dependencies="23 28 29 30 31 32 33 43 44"/>
      <Unknown index="28" dependencies="28"/>
      <Unknown index="29" dependencies="29"/>
      <Unknown index="30" dependencies="30"/>
      <Unknown index="31" dependencies="31"/>
      <Unknown index="32" dependencies="32"/>
      <Unknown index="33" dependencies="33"/>
      <Unknown index="34" dependencies="34"/>
      <Unknown index="35" dependencies="35"/>
      <Unknown index="36" dependencies="24 42"/>
      <Unknown index="37" dependencies="25 42"/>
      <Unknown index="38" dependencies="24 32 34 42"/>
      <Unknown index="39" dependencies="25 33 35 42"/>
      <Unknown index="40" dependencies="28 29 30 31 32 43"/>
      <Unknown index="41" dependencies="28 29 30 31 33 44"/>
      <Unknown index="42" dependencies="42"/>
    </Outputs>
    <Derivatives>
      <Unknown index="47" dependencies="29"/>
      <Unknown index="48" dependencies="31"/>
      <Unknown index="49" dependencies="43"/>
      <Unknown index="50" dependencies="44"/>
      <Unknown index="51" dependencies="45"/>
      <Unknown index="52" dependencies="46"/>
      <Unknown index="53" dependencies="23 28 29 31 32 33 43 44"/>
      <Unknown index="54" dependencies="29 30 31 32 33 43 44"/>
      <Unknown index="55" dependencies="24 28 29 30 31 32 34 42 43"/>
      <Unknown index="56" dependencies="25 28 29 30 31 33 35 42 44"/>
      <Unknown index="57" dependencies="24 32 34 42 45"/>
      <Unknown index="58" dependencies="25 33 35 42 46"/>
      <Unknown index="59" dependencies="22"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
