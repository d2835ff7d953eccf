<?xml version="1.0" encoding="utf-8" ?>
<OspSystemStructure
        xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
        xsi:schemaLocation="http://opensimulationplatform.com/MSMI/OSPSystemStructure ../../../data/xsd/OspSystemStructure.xsd"
        xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"
        version="0.1">
    <StartTime>0.01</StartTime>
    <BaseStepSize>1e-4</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="CraneController" source="../fmi2/CraneController.fmu" stepSize="2e-4">
            <InitialValues>
                <InitialValue variable="cl1_min">
                    <Real value="2.2"/>
                </InitialValue>
                <InitialValue variable="cl1_max">
                    <Real value="3.8"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="KnuckleBoomCrane" source="../fmi2/KnuckleBoomCrane.fmu" stepSize="2.03e-4">
            <InitialValues/>
        </Simulator>
        <Simulator name="TrueIdentity" source="../fmi1/identity.fmu" stepSize="2.03e-4">
            <InitialValues>
                <InitialValue variable="booleanIn">
                    <Boolean value="true"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="OneIdentity" source="../fmi1/identity.fmu" stepSize="2.03e-4">
            <InitialValues>
                <InitialValue variable="booleanIn">
                    <Boolean value="true"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
    <Functions>
        <LinearTransformation name="myScaling" factor="0.1" offset="123.4"/>
        <Sum name="mySum" inputCount="3"/>
    </Functions>
    <Connections>
        <SignalConnection>
            <Variable simulator="KnuckleBoomCrane" name="p_Crane.f[1]"/>
            <Signal function="mySum" name="in[0]"/>
        </SignalConnection>

        <VariableConnection>
            <Variable simulator="CraneController" name="p_Crane.e[1]"/>
            <Variable simulator="KnuckleBoomCrane" name="p_Crane.e[1]"/>
        </VariableConnection>

        <SignalConnection>
            <Variable simulator="KnuckleBoomCrane" name="p_Crane.f[2]"/>
            <Signal function="mySum" name="in[1]"/>
        </SignalConnection>
        <SignalConnection>
            <Variable simulator="KnuckleBoomCrane" name="p_Crane.f[3]"/>
            <Signal function="mySum" name="in[2]"/>
        </SignalConnection>
        <SignalConnection>
            <Signal function="mySum" name="out"/>
            <Variable simulator="CraneController" name="p_Crane.f[1]"/>
        </SignalConnection>

        <SignalConnection>
            <Variable simulator="TrueIdentity" name="realOut"/>
            <Signal function="myScaling" name="in"/>
        </SignalConnection>
        <SignalConnection>
            <Signal function="myScaling" name="out"/>
            <Variable simulator="OneIdentity" name="realIn"/>
        </SignalConnection>
    </Connections>
</OspSystemStructure>
