<?xml version="1.0" encoding="UTF-8"?>
<!-- held out of every training run: merge on a road with one tighter 90-degree bend (2 m radius) and traffic in the target lane, to test whether a policy holds on a road it never saw. -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="plodder" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.03" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1">
        <param key="hero_sumo.role" value="blocker"/>
    </vType>
    <!-- SUMO's traffic: faster than the blocker, slower than the robots; Krauss car-following with
         driver imperfection (sigma, seeded by the env) and SUMO's lane-change model -->
    <vType id="car" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.06" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0.3" color="1,0.8,0.1"/>

    <route id="road" edges="road"/>
    <vehicle id="blocker" type="plodder" route="road" depart="0" departLane="0" departPos="2.2" departSpeed="0.03"/>
    <vehicle id="learner_0" type="robot" route="road" depart="0" departLane="0" departPos="1.2" departSpeed="0"/>
    <vehicle id="learner_1" type="robot" route="road" depart="0" departLane="1" departPos="1.0" departSpeed="0"/>
    <vehicle id="learner_2" type="robot" route="road" depart="0" departLane="1" departPos="1.9" departSpeed="0"/>
    <!-- the target lane's traffic: two cars at random free places ahead (SUMO's seed), and a car
         entering behind every 15 s -->
    <vehicle id="car_a" type="car" route="road" depart="0" departLane="1" departPos="random_free" departSpeed="0.05"/>
    <vehicle id="car_b" type="car" route="road" depart="0" departLane="1" departPos="random_free" departSpeed="0.05"/>
    <flow id="behind" type="car" route="road" begin="5" end="40" period="15" departLane="1" departPos="0" departSpeed="0.05"/>
</routes>
