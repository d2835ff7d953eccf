<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="NativeOscillator" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="Coupled mass-spring oscillator in C (test unit)" generationTool="cranesim tests (gcc)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="NativeOscillator" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="mass" valueReference="0" causality="parameter" variability="fixed" initial="exact"><Real start="1" unit="kg"/></ScalarVariable>
    <ScalarVariable name="stiffness" valueReference="1" causality="parameter" variability="fixed" initial="exact"><Real start="1" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="coupling_stiffness" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="v0" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="x_other" valueReference="5" causality="input" variability="continuous"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="6" causality="output" variability="continuous"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="7" causality="output" variability="continuous"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
