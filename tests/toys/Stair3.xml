<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Stair3" instantiationToken="{0f3a2b7c-5d1e-4c8a-9b6f-3e2d1c0b9a87}">
  <ModelExchange modelIdentifier="Stair3"/>
  <CoSimulation modelIdentifier="Stair3" canHandleVariableCommunicationStepSize="true" mightReturnEarlyFromDoStep="true"/>
  <DefaultExperiment startTime="0" stopTime="12" stepSize="0.3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Int32 name="counter" valueReference="1" causality="output" variability="discrete" initial="exact" start="1"/>
    <Int32 name="last" valueReference="2" causality="parameter" variability="fixed" start="10"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
