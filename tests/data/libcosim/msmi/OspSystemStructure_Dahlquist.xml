<?xml version="1.0" encoding="utf-8" ?>
<OspSystemStructure
        xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"
        version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.01</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="dq" source="../fmi2/Dahlquist.fmu">
        </Simulator>
    </Simulators>
    <Connections>
    </Connections>
</OspSystemStructure>
