<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.01</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="example" source="../fmi2/StateInitExample.fmu">
            <InitialValues>
                <InitialValue variable="Parameters.Integrator1_x0">
                    <Real value="10.0" />
                </InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
    <Connections>
    </Connections>
</OspSystemStructure>
