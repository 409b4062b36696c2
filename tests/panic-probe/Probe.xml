<?xml version="1.0" encoding="UTF-8"?>
<!-- The panic probe (tests/panic-probe): fmi2DoStep panics when the input x > 1. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="PanicProbe"
  guid="{7c0e3d52-0b8e-4b43-9d1e-2f0d6a1c9e11}"
  description="Test FMU: doStep panics for x &gt; 1"
  generationTool="model-description (hand-written XML)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="PanicProbe" canHandleVariableCommunicationStepSize="true" canNotUseMemoryManagementFunctions="true"/>
  <LogCategories>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="x" valueReference="0" causality="input" variability="continuous" description="Input; doStep panics for x &gt; 1">
      <Real start="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" description="Steps taken">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
