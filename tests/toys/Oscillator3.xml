<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Oscillator3" instantiationToken="{8e1d7c3b-2a4f-4b6e-9d0c-1f2e3d4c5b6a}" description="x'' = -w^2 x, v kicked at t = 1 s (a time event); both interfaces" generationTool="bogie toys" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="Oscillator3" needsCompletedIntegratorStep="false"/>
  <CoSimulation modelIdentifier="Oscillator3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="exact" start="1"/>
    <Float64 name="v" valueReference="2" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="der(x)" valueReference="3" causality="local" variability="continuous" initial="calculated" derivative="1"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" derivative="2"/>
    <Float64 name="w" valueReference="5" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="kick" valueReference="6" causality="parameter" variability="fixed" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="2"/>
    <ContinuousStateDerivative valueReference="3"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
