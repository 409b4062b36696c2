<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Feedthrough" guid="{a7f3c2d1-6e5b-4a49-8c3d-2b1a0f9e8d7c}" description="Every FMI 2.0 type in and out" generationTool="bogie toys" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Feedthrough" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <SimpleType name="Level"><Enumeration><Item name="Low" value="1"/><Item name="Mid" value="2"/><Item name="High" value="3"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.25"/>
  <ModelVariables>
    <ScalarVariable name="Real_input" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="Real_tunable_parameter" valueReference="1" causality="parameter" variability="tunable"><Real start="0.25"/></ScalarVariable>
    <ScalarVariable name="Real_output" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="time_output" valueReference="3" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="Integer_input" valueReference="0" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="Integer_parameter" valueReference="1" causality="parameter" variability="fixed"><Integer start="7"/></ScalarVariable>
    <ScalarVariable name="Integer_output" valueReference="2" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="Enumeration_input" valueReference="3" causality="input" variability="discrete"><Enumeration declaredType="Level" start="1"/></ScalarVariable>
    <ScalarVariable name="Enumeration_output" valueReference="4" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Level"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="5" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="Boolean_input" valueReference="0" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="Boolean_parameter" valueReference="1" causality="parameter" variability="fixed"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="Boolean_output" valueReference="2" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="String_input" valueReference="0" causality="input" variability="discrete"><String start="in"/></ScalarVariable>
    <ScalarVariable name="String_parameter" valueReference="1" causality="parameter" variability="fixed"><String start="-param"/></ScalarVariable>
    <ScalarVariable name="String_output" valueReference="2" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
    <ScalarVariable name="String_steps" valueReference="3" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="1 2"/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="7" dependencies="5 6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="13" dependencies="11 12"/>
      <Unknown index="16" dependencies="14 15"/>
      <Unknown index="17" dependencies="14"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/><Unknown index="4"/><Unknown index="7"/><Unknown index="9"/><Unknown index="10"/><Unknown index="13"/><Unknown index="16"/><Unknown index="17"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
