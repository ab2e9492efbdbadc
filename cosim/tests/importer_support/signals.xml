<?xml version="1.0" encoding="UTF-8"?>
<!-- The modelDescription of signals.c; the tests replace @VARIABLE_STEP@
     with true or false (canHandleVariableCommunicationStepSize). -->
<fmiModelDescription fmiVersion="2.0" modelName="signals" guid="{signals}" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="signals" canHandleVariableCommunicationStepSize="@VARIABLE_STEP@"/>
  <DefaultExperiment startTime="0" stopTime="10"/>
  <ModelVariables>
    <ScalarVariable name="u_c" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u_d" valueReference="1" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="3" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="4" causality="input" variability="discrete"><String start=""/></ScalarVariable>
    <ScalarVariable name="y_c" valueReference="5" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y_d" valueReference="6" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y_k" valueReference="7" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="y_b" valueReference="8" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="y_s" valueReference="9" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
    <ScalarVariable name="x" valueReference="10" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="11" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="h_last" valueReference="12" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="terminate_at" valueReference="13" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="14" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
