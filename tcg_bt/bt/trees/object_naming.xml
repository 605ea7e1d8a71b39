<?xml version="1.0"?>
<!-- The object-naming intervention (NAO) with a simulated participant in parallel.
     `tcg-bt run object_naming.xml`; the participant is injected (random or scripted). -->
<root BTCPP_format="4" main_tree_to_execute="object_naming" task="object_naming">
  <BehaviorTree ID="object_naming">
    <Parallel name="object_naming" policy="success_on_one">
      <SimParticipant name="participant"/>
      <TCGSelector name="tcg">
        <NaoAction name="COMMAND"/>
        <NaoAction name="PROMPT"/>
        <NaoAction name="REWARD"/>
        <NaoAction name="ABORT"/>
      </TCGSelector>
    </Parallel>
  </BehaviorTree>
</root>
