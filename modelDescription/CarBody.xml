<?xml version="1.0" encoding="UTF-8"?>
<!-- The single source of truth for CarBody's interface: fmu-carbody reads this file at
     build time (value references, start values, ranges, GUID), and `bogie pack` ships
     it as the FMU's modelDescription.xml. Value references are dense, in document
     order, unique across types. Change the GUID when the interface changes. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="CarBody"
  guid="{2b7c9e14-8d3f-4a61-b0e5-5c1a7f92d3e6}"
  description="Carbody of a railway vehicle, bounce and pitch (2 DOF), on the secondary suspensions of two bogies: the bogies' bounce z_b, v_b in, the secondary forces F_s on the bogies out (for two BogieTrack FMUs). Exact (matrix-exponential) integration of the linear system, the bogies' bounce ramped over a step."
  author="Bogie damper monitoring project"
  version="1.0.0"
  copyright="Bogie damper monitoring project"
  license="MIT"
  generationTool="model-description (hand-written XML)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="CarBody"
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
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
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
    <Category name="logEvents" description="Model events: the equilibrium taken at the first step"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.00048828125"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="m_c" valueReference="0" causality="parameter" variability="fixed" description="Carbody mass (the default puts 167 kN, BogieTrack's F_s start, on each bogie)">
      <Real unit="kg" start="34047" min="0" max="1e9"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="J_c" valueReference="1" causality="parameter" variability="fixed" description="Carbody pitch moment of inertia">
      <Real unit="kg.m2" start="1.7e6" min="0" max="1e12"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="a_c" valueReference="2" causality="parameter" variability="fixed" description="Half the distance between the bogie pivots">
      <Real unit="m" start="9.5" min="0" max="1000"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="k_s" valueReference="3" causality="parameter" variability="fixed" description="Vertical stiffness of the secondary suspension of one bogie (both air springs together)">
      <Real unit="N/m" displayUnit="MN/m" start="6e5" min="0" max="1e12"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="c_s" valueReference="4" causality="parameter" variability="fixed" description="Vertical damping of the secondary suspension of one bogie (both dampers together)">
      <Real unit="N.s/m" displayUnit="kN.s/m" start="3e4" min="0" max="1e12"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed" description="Gravitational acceleration">
      <Real unit="m/s2" start="9.81" min="0" max="100"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="dz_c0" valueReference="6" causality="parameter" variability="fixed" description="Initial bounce of the carbody from its equilibrium with the bogies (z down): 0 starts at rest">
      <Real unit="m" displayUnit="mm" start="0" min="-1" max="1"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="dtheta_c0" valueReference="7" causality="parameter" variability="fixed" description="Initial pitch of the carbody from its equilibrium with the bogies (front end down positive)">
      <Real unit="rad" displayUnit="mrad" start="0" min="-0.1" max="0.1"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="front.z_b" valueReference="8" causality="input" variability="continuous" description="Bounce z_b of the front bogie (BogieTrack's z_b, from its unloaded position, z down); ramped with front.v_b over a step">
      <Real unit="m" displayUnit="mm" start="0" min="-10" max="10"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="front.v_b" valueReference="9" causality="input" variability="continuous" description="Bounce velocity v_b of the front bogie (held over a communication step)">
      <Real unit="m/s" start="0" min="-100" max="100"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="rear.z_b" valueReference="10" causality="input" variability="continuous" description="Bounce z_b of the rear bogie; ramped with rear.v_b over a step">
      <Real unit="m" displayUnit="mm" start="0" min="-10" max="10"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="rear.v_b" valueReference="11" causality="input" variability="continuous" description="Bounce velocity v_b of the rear bogie (held over a communication step)">
      <Real unit="m/s" start="0" min="-100" max="100"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="front.F_s" valueReference="12" causality="output" variability="continuous" description="Force of the secondary suspension on the front bogie, down positive, static load included: connect to the front BogieTrack's F_s">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="rear.F_s" valueReference="13" causality="output" variability="continuous" description="Force of the secondary suspension on the rear bogie, down positive, static load included: connect to the rear BogieTrack's F_s">
      <Real unit="N" displayUnit="kN"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="z_c" valueReference="14" causality="output" variability="continuous" description="Carbody bounce displacement at its centre (from the position where the bogies and the secondary springs are unloaded, z down)">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="theta_c" valueReference="15" causality="output" variability="continuous" description="Carbody pitch angle (front end down positive)">
      <Real unit="rad" displayUnit="mrad"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="v_c" valueReference="16" causality="output" variability="continuous" description="Carbody bounce velocity">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="omega_c" valueReference="17" causality="output" variability="continuous" description="Carbody pitch rate">
      <Real unit="rad/s"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="a_z" valueReference="18" causality="output" variability="continuous" description="Carbody bounce acceleration at its centre (z down)">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="alpha_c" valueReference="19" causality="output" variability="continuous" description="Carbody pitch acceleration">
      <Real unit="rad/s2"/></ScalarVariable>
    <!-- 21 --><ScalarVariable name="front.a_z" valueReference="20" causality="output" variability="continuous" description="Carbody vertical acceleration above the front pivot (ride comfort)">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 22 --><ScalarVariable name="rear.a_z" valueReference="21" causality="output" variability="continuous" description="Carbody vertical acceleration above the rear pivot (ride comfort)">
      <Real unit="m/s2"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="13" dependencies="9 10"/>
      <Unknown index="14" dependencies="11 12"/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies="9 10 11 12"/>
      <Unknown index="20" dependencies="9 10 11 12"/>
      <Unknown index="21" dependencies="9 10 11 12"/>
      <Unknown index="22" dependencies="9 10 11 12"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
