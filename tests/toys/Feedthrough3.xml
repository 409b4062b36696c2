<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Feedthrough3" instantiationToken="{6b1d4e2a-8c3f-4a5b-9d7e-1f0a2b3c4d5e}">
  <CoSimulation modelIdentifier="Feedthrough3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.25"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x_in" valueReference="1" causality="input" variability="continuous" unit="m" start="0.5"/>
    <Float64 name="x_out" valueReference="2" causality="output" variability="continuous" unit="m"/>
    <Float64 name="integral" valueReference="3" causality="output" variability="continuous"/>
    <Float64 name="gain" valueReference="4" causality="parameter" variability="tunable" start="2"/>
    <Int32 name="n_in" valueReference="5" causality="input" variability="discrete" start="3"/>
    <Int32 name="n_out" valueReference="6" causality="output" variability="discrete"/>
    <Boolean name="b_in" valueReference="7" causality="input" variability="discrete" start="true"/>
    <Boolean name="b_out" valueReference="8" causality="output" variability="discrete"/>
    <String name="s_in" valueReference="9" causality="input" variability="discrete"><Start value="rail"/></String>
    <String name="s_out" valueReference="10" causality="output" variability="discrete"/>
    <String name="resources" valueReference="11" causality="output" variability="discrete" description="the resourcePath the importer gave"/>
    <Int64 name="big" valueReference="12" causality="output" variability="discrete"/>
    <Float64 name="curve" valueReference="13" causality="output" variability="discrete"><Dimension start="3"/></Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1 4"/>
    <Output valueReference="3"/>
    <Output valueReference="6" dependencies="5"/>
    <Output valueReference="8" dependencies="7"/>
    <Output valueReference="10" dependencies="9"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="13"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
  </ModelStructure>
</fmiModelDescription>
