<?xml version='1.0' encoding='utf-8'?>
<routes>
  <vType id="ego" vClass="passenger" length="4.08" width="1.61" mass="1498" maxSpeed="41.6667" emergencyDecel="9.81">
    <param key="maximumPower" value="60000" />
    <param key="maxDriveForce" value="5500" />
    <param key="tyreFriction" value="1" />
    <param key="rollDragCoefficient" value="0.012" />
    <param key="airDragCoefficient" value="0.48" />
    <param key="frontSurfaceArea" value="1.8" />
    <param key="airDensity" value="1.2" />
  </vType>
  <vType id="style_normal" carFollowModel="IDM" minGap="2.5" delta="4" speedDev="0" jmStopSignWait="1.0" accel="1.8" decel="2.5" tau="1.2" speedFactor="0.98" jmStoplineGap="2.0" jmStoplineGapMinor="2.0">
    <param key="draw.accel" value="1.4 2.2" />
    <param key="draw.decel" value="2.1 2.9" />
    <param key="draw.tau" value="1.0 1.4" />
    <param key="draw.speedFactor" value="0.96 1.0" />
    <param key="draw.jmStoplineGap" value="1.0 3.0" />
    <param key="draw.jmStoplineGapMinor" value="1.0 3.0" />
  </vType>
  <vType id="style_aggressive" carFollowModel="IDM" minGap="2.5" delta="4" speedDev="0" jmStopSignWait="1.0" accel="2.6" decel="3.8" tau="0.8" speedFactor="1.03" jmStoplineGap="1.5" jmStoplineGapMinor="1.5">
    <param key="draw.accel" value="2.2 3.0" />
    <param key="draw.decel" value="3.4 4.2" />
    <param key="draw.tau" value="0.6 1.0" />
    <param key="draw.speedFactor" value="1.01 1.05" />
    <param key="draw.jmStoplineGap" value="1.0 2.5" />
    <param key="draw.jmStoplineGapMinor" value="1.0 2.5" />
  </vType>
  <vType id="style_conservative" carFollowModel="IDM" minGap="2.5" delta="4" speedDev="0" jmStopSignWait="1.0" accel="1.2" decel="1.8" tau="1.6" speedFactor="0.90" jmStoplineGap="2.5" jmStoplineGapMinor="2.5">
    <param key="draw.accel" value="1.0 1.4" />
    <param key="draw.decel" value="1.5 2.1" />
    <param key="draw.tau" value="1.4 1.9" />
    <param key="draw.speedFactor" value="0.86 0.94" />
    <param key="draw.jmStoplineGap" value="1.5 3.0" />
    <param key="draw.jmStoplineGapMinor" value="1.5 3.0" />
  </vType>
  <route id="main" edges="start_to_stop stop_to_end" />
  <vehicle id="ego" type="ego" route="main" depart="0" departPos="0" departSpeed="0" />
</routes>